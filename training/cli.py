"""`tipforce train` and `tipforce reproduce` (registered on the root app by app/cli.py)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import TypeVar

import typer

_Cfg = TypeVar("_Cfg")

NO_DATA = ("no benchmark at {path}: make one with `tipforce simulate --out {path}` "
           "(it writes manifest.json and one folder per regime)")


def _check_data(data: Path) -> None:
    if not (data / "manifest.json").exists():
        raise typer.BadParameter(NO_DATA.format(path=data), param_hint="--data")


def _parse_context(items: list[str]) -> dict[str, str] | None:
    out: dict[str, str] = {}
    for item in items:
        for part in item.split(","):
            name, sep, value = part.partition("=")
            if not sep or not name or not value:
                raise typer.BadParameter(f"{part!r}: expected LABEL=VALUE", param_hint="--context")
            out[name.strip()] = value.strip()
    return out or None


def _data_note(data: Path) -> tuple[str, str]:
    """Return the label's unit and what kind of data the dataset holds (for messages)."""
    from physics.dataset import Dataset

    ds = Dataset(data)
    kind = "real recordings" if ds.doc.get("kind") == "recorded" else "simulated data"
    return ds.schema.label.unit, kind


def _train_film(data: Path, out: Path, *, seed: int, epochs: int, minutes: float | None,
                unsupported: dict[str, bool], context: dict[str, str] | None = None) -> None:
    """Pretrain the FiLM LSTM (backbone, projectors, head and z₀) and save its checkpoint."""
    from rich.console import Console

    from training.film_train import load_film_checkpoint
    from training.tables.table4_cli import train_film

    given = [flag for flag, set_ in unsupported.items() if set_]
    if given:
        raise typer.BadParameter(f"{', '.join(given)} not supported with --arch lstm_film "
                                 "(it trains with the shared window recipe's settings)",
                                 param_hint="--arch")
    try:
        path = train_film(data=data, out=out, seed=seed, max_minutes=minutes, max_epochs=epochs,
                          context=context)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--data/--context") from exc
    _, doc = load_film_checkpoint(path)
    best = min(doc["history"], key=lambda h: h["val_mse"])
    unit, kind = _data_note(data)
    Console().print(f"[bold]lstm_film[/]: best epoch {best['epoch']} of {len(doc['history'])}, "
                    f"{doc['history'][-1]['seconds']:.0f} s; inner-split RMSE (z₀, streamed) "
                    f"{best['val_rmse_adc']:.2f} {unit} ({kind}) → {path}\n"
                    f"next: tipforce export --checkpoint {path} --out ARTIFACTS_DIR")


def _is_real(data: Path) -> bool:
    """Return whether a dataset holds recordings of a schema other than the simulator's."""
    from physics.dataset import Dataset
    from signals.swab import SWAB

    return Dataset(data).schema != SWAB


def _reproduce_real(table: str, data: Path, out: Path, *, seeds: int, jobs: int, k: int,
                    epochs: int | None, minutes: float | None, command: str) -> Path:
    """Run Table I or IV of a recorded dataset (training/tables/real_table*.py)."""
    import dataclasses

    if table == "1":
        from training.tables.real_table1 import RealTable1Config, run_real_table1

        cfg1 = RealTable1Config(seeds=seeds, jobs=jobs, progress=True)
        cfg1.train = run_budget(cfg1.train, minutes, epochs)
        run_real_table1(data, out, cfg1, command=command)
        return out / "table1.md"
    if table == "4":
        from training.tables.real_table4 import RealTable4Config, run_real_table4

        cfg4 = RealTable4Config(seeds=tuple(range(seeds)), jobs=jobs, k=k)
        cfg4 = dataclasses.replace(cfg4, pretrain=run_budget(cfg4.pretrain, minutes, epochs))
        run_real_table4(data, out, cfg4, command=command)
        return out / "table4.md"
    raise typer.BadParameter(f"recorded data: tables 1 and 4 are defined, not {table!r}",
                             param_hint="--table")


def run_budget(train: _Cfg, minutes: float | None, epochs: int | None) -> _Cfg:
    """Return the TrainConfig with the per-run budget the user gave."""
    import dataclasses

    if minutes is not None:
        train = dataclasses.replace(train, max_minutes=minutes)  # type: ignore[type-var]
    if epochs is not None:
        train = dataclasses.replace(train, max_epochs=epochs)  # type: ignore[type-var]
    return train


def register(app: typer.Typer) -> None:
    """Add the training commands to the root CLI."""

    @app.command("train")
    def train_cmd(
        data: Path = typer.Option(..., "--data", help="Benchmark folder (manifest.json)."),
        arch: str = typer.Option("lstm", "--arch",
                                 help="mlp, cnn, tcn, transformer, lstm, or lstm_film (the "
                                 "FiLM backbone the server loads: `tipforce export` it)."),
        out: Path = typer.Option(..., "--out", help="Checkpoint file to write (.pt)."),
        seed: int = typer.Option(0, "--seed"),
        T: int = typer.Option(100, "--T", help="Window length (samples at 300 Hz)."),
        epochs: int = typer.Option(40, "--epochs", help="Maximum epochs."),
        patience: int = typer.Option(6, "--patience", help="Early-stopping patience."),
        lr: float = typer.Option(1e-3, "--lr"),
        minutes: float | None = typer.Option(None, "--minutes", help="Wall-clock cap."),
        drop: list[str] = typer.Option([], "--drop",
                                       help="Channel group (or channel) to remove, repeatable; "
                                       "swab groups: position, velocity, torque, ft."),
        context: list[str] = typer.Option([], "--context",
                                          help="LABEL=VALUE of the regime to train on "
                                          "(default: the swab baseline, or the dataset's one "
                                          "regime with train trials)."),
        fraction: float = typer.Option(1.0, "--fraction", help="Share of training trials."),
        naive: bool = typer.Option(False, "--naive", help="Per-window formulation (slow)."),
        tbptt: bool = typer.Option(False, "--tbptt",
                                   help="The older per-architecture formulation (TBPTT streams "
                                   "for the LSTM) instead of the shared window recipe."),
    ) -> None:
        """Train one architecture on the baseline regime and save a checkpoint."""
        from rich.console import Console

        from training.checkpoint import save_checkpoint
        from training.data import load_splits
        from training.evaluate import trial_predictions
        from training.metrics import evaluate
        from training.models import architecture
        from training.trainer import TrainConfig, model_mode, train

        _check_data(data)
        regime = _parse_context(context)
        if arch == "lstm_film":
            _train_film(data, out, seed=seed, epochs=epochs, minutes=minutes, context=regime,
                        unsupported={"--T": T != 100, "--lr": lr != 1e-3, "--drop": bool(drop),
                                     "--fraction": fraction != 1.0, "--naive": naive,
                                     "--tbptt": tbptt,
                                     "--patience": patience != 6})
            return
        try:
            architecture(arch)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--arch") from exc
        console = Console()
        try:
            splits = load_splits(data, drop=tuple(drop), train_fraction=fraction,
                                 subset_seed=seed, regime=regime)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--data/--drop/--context") from exc
        cfg = TrainConfig(arch=arch, seed=seed, T=T, max_epochs=epochs, patience=patience,
                          lr=lr, max_minutes=minutes,
                          formulation="naive" if naive else "tbptt" if tbptt else "windows")
        res = train(splits, cfg, progress=True)
        preds = trial_predictions(res.model, splits.val, splits.norm, mode=model_mode(cfg),
                                  T=T)
        ev = evaluate(preds)["pooled"]
        from dataclasses import asdict

        save_checkpoint(out, model=res.model, arch=arch, config=res.model.config,
                        normalisation=splits.norm, features=splits.features, T=T,
                        data_digest=splits.digest, train_config=asdict(cfg),
                        metrics={k: float(v) for k, v in ev.items()},
                        history=[asdict(h) for h in res.history],
                        signal_schema=splits.schema.to_dict(), context=splits.context)
        unit, kind = _data_note(data)
        console.print(f"[bold]{arch}[/]: {res.n_params:,} parameters, best epoch "
                      f"{res.best_epoch}, {res.seconds:.0f} s; validation RMSE "
                      f"{ev['rmse']:.2f} {unit}, R² {ev['r2']:.4f} ({kind}) → {out}")

    @app.command("reproduce")
    def reproduce_cmd(
        table: str = typer.Option(..., "--table", help="1, 2, 3, 4 or window (RMSE vs T)."),
        data: Path = typer.Option(Path("data/bench"), "--data", help="Benchmark folder."),
        out: Path = typer.Option(Path("results"), "--out", help="Report folder."),
        seeds: int = typer.Option(5, "--seeds", min=1),
        quick: bool = typer.Option(False, "--quick", help="Reduced run (< 10 min on 2 cores)."),
        budget: float | None = typer.Option(None, "--budget-minutes",
                                            help="Quick runs: training minutes per table."),
        minutes_per_run: float | None = typer.Option(
            None, "--minutes-per-run", help="Cap of each training run (Table 4: of "
            "each seed's pretraining) "
            "in CPU minutes per thread (= wall minutes on an idle core; the same for every "
            "architecture; recorded in the table)."),
        epochs_per_run: int | None = typer.Option(
            None, "--epochs-per-run", min=1, help="Epochs (10,000 windows each) of each "
            "training run (Table 4: of pretraining). Without --minutes-per-run this budget "
            "is the same on every machine; a CPU-time cap is not (docs/results/training/"
            "README.md: one epoch took 24 s, then 37 s, on one machine an hour apart)."),
        jobs: int = typer.Option(1, "--jobs", min=1, help="Training runs (Table 4: seeds) at "
                                 "once (one process and one thread each; 2 on a 2-core machine)."),
        k: int = typer.Option(5, "--k", help="Table 4: support trials per regime."),
        oracle: bool = typer.Option(True, "--oracle/--no-oracle",
                                    help="Table 4: oracle reference row (needs `oracle` trials)."),
        backbone: str | None = typer.Option(None, "--backbone",
                                            help="Table 4: pretrained FiLM checkpoint to reuse."),
    ) -> None:
        """Reproduce one of the paper's tables on the (simulated) benchmark."""
        from rich.console import Console

        _check_data(data)
        console = Console()
        command = "tipforce " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if _is_real(data):
            md = _reproduce_real(table, data, out, seeds=seeds, jobs=jobs, k=k,
                                 epochs=epochs_per_run, minutes=minutes_per_run,
                                 command=command)
            console.print(f"Table {table} (real recordings) → {md}")
            return
        if table == "4":
            from training.tables.table4_cli import reproduce_table4

            md = reproduce_table4(data=data, out=out, seeds=seeds, quick=quick, k=k,
                                  oracle=oracle, backbone=backbone, command=command,
                                  jobs=jobs, pretrain_minutes=minutes_per_run,
                                  pretrain_epochs=epochs_per_run)
            console.print(f"Table IV → {md}")
            return

        from training.tables.reproduce import TABLES, ReproduceConfig, quick_config, reproduce

        if table not in TABLES:
            raise typer.BadParameter(f"expected one of {', '.join(TABLES)} or 4",
                                     param_hint="--table")
        cfg = quick_config(seeds) if quick else ReproduceConfig(seeds=seeds)
        if budget is not None:
            cfg.budget_minutes = budget
        cfg.train = run_budget(cfg.train, minutes_per_run, epochs_per_run)
        cfg.progress = True
        cfg.jobs = jobs
        doc = reproduce(table, data, out, cfg, command=command)
        name = f"table{table}" if table.isdigit() else f"table_{table}"
        console.print(f"Table {table} ({doc['wall_seconds'] / 60:.1f} min) → "
                      f"{out / (name + '.md')}")

    @app.command("export")
    def export_cmd(
        checkpoint: Path = typer.Option(..., "--checkpoint", help="FiLM checkpoint (.pt)."),
        out: Path = typer.Option(..., "--out", help="Folder for the ONNX artifact set."),
        window: int = typer.Option(100, "--window", help="Window length of the window graph."),
    ) -> None:
        """Export a FiLM checkpoint as the ONNX artifact set the server loads."""
        from rich.console import Console

        from training.tables.table4_cli import export_film

        if not checkpoint.exists():
            raise typer.BadParameter(f"no such file: {checkpoint}", param_hint="--checkpoint")
        Console().print(f"artifacts → {export_film(checkpoint, out, window=window)}")
