"""`tipforce calibrate REAL_DIR --model ARTIFACTS --out DIR`."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Attach `calibrate` to the root command."""

    @app.command("calibrate")
    def calibrate_cmd(
        real_dir: Path = typer.Argument(..., help="Folder of real swab recordings of one "
                                        "regime (trial files: CSV + JSON sidecar, or Parquet)."),
        out: Path = typer.Option(..., "--out", help="Folder for report.json, report.md, the "
                                 "calibrated benchmark and the backbones."),
        model: Path = typer.Option(..., "--model", help="The served backbone: an exported "
                                   "ONNX artifact set (`tipforce export --out`)."),
        k: int = typer.Option(5, "--k", help="Real support trials (the rest are held out)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the support draw and training."),
        protocol: str = typer.Option("paper", "--protocol", help="The protocol of the served "
                                     "backbone's benchmark (the calibrated one follows it)."),
        bench_seed: int = typer.Option(0, "--bench-seed", help="The served benchmark's seed "
                                       "(the paper protocol's shared motion plan)."),
        epochs: int = typer.Option(12, "--epochs", help="Epochs of each backbone trained "
                                   "(fixed, so a busy machine changes no figure)."),
        train_trials: int = typer.Option(40, "--train-trials", help="Calibrated benchmark: "
                                         "training trials."),
        real_only: bool = typer.Option(True, "--real-only/--no-real-only", help="Also train "
                                       "the backbone on the K real trials alone (a row)."),
        ablation: bool = typer.Option(False, "--ablation/--no-ablation", help="Also train "
                                      "the calibrated rows' recipe on the nominal simulator "
                                      "(rows nominal_sim_*: what calibration itself adds)."),
    ) -> None:
        """Calibrate the simulator to real recordings, retrain, and score on held-out trials.

        Every row of the table is scored on the held-out real recordings; see
        docs/calibrate.md for what each row is.
        """
        from rich.console import Console

        from signals.errors import TipforceError
        from training.calibrate.pipeline import CalibrateConfig, run

        console = Console()
        if not (model / "artifacts.json").exists():
            raise typer.BadParameter(f"{model}: no artifacts.json (expected an exported ONNX "
                                     "artifact set)", param_hint="--model")
        cfg = CalibrateConfig(real_dir=real_dir, out=out, model=model, k=k, seed=seed,
                              protocol=protocol, bench_seed=bench_seed, epochs=epochs,
                              train_trials=train_trials, val_trials=max(2, train_trials // 4),
                              real_only=real_only, nominal_mix=ablation)
        try:
            result = run(cfg, say=lambda msg: console.print(f"[dim]{msg}[/dim]"))
        except (TipforceError, ValueError) as exc:
            console.print(f"[red]error:[/red] {exc}")
            raise typer.Exit(2) from exc
        for r in result.rows:
            console.print(f"{r.name:22s} {r.test_rmse:8.2f} ADC  {r.note}")
        console.print(f"report → {out / 'report.md'} (real held-out trials; "
                      f"{result.seconds['total']:.0f} s)")
