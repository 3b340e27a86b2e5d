"""`tipforce reproduce`: the paper's Tables I–III (and two studies beyond it) on a benchmark.

Every number is measured in this run on the given (simulated) dataset; the paper's
numbers are printed beside ours for comparison only (``training.paper``).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from training.data import ABLATIONS, load_splits, select_features
from training.evaluate import trial_predictions
from training.metrics import TrialPrediction, evaluate, wilcoxon_p
from training.models import TABLE1, architecture
from training.tables.runs import Done, Task, _trial_means, run_one, run_tasks, summarise
from training.trainer import TrainConfig, train

# the runs' machinery lived here; these names stay importable from this module
__all__ = ["TABLES", "Done", "ReproduceConfig", "Task", "quick_config", "reproduce", "run_one",
           "run_tasks", "summarise"]

log = logging.getLogger(__name__)

FRACTIONS = (0.10, 0.15, 0.30, 0.50, 1.00)
T_SWEEP = (25, 50, 100, 200, 300, 600)


@dataclass
class ReproduceConfig:
    """What a reproduction run does; ``quick`` caps training time to fit a time budget."""

    seeds: int = 5
    quick: bool = False
    archs: tuple[str, ...] = TABLE1
    fractions: tuple[float, ...] = FRACTIONS
    ablations: tuple[str, ...] = tuple(ABLATIONS)
    t_sweep: tuple[int, ...] = T_SWEEP
    train: TrainConfig = field(default_factory=TrainConfig)
    budget_minutes: float = 7.0  # quick: total training minutes shared by a table's runs
    eval_stride: int = 1  # window models' validation windows (1 = every labelled sample)
    latency_reps: int = 200
    progress: bool = False
    jobs: int = 1  # training runs at once (one process each, one torch thread each)


def quick_config(seeds: int, **kw: Any) -> ReproduceConfig:
    """Return the reduced configuration of ``--quick`` (< 10 minutes per table on 2 cores)."""
    return ReproduceConfig(seeds=seeds, quick=True, eval_stride=4, latency_reps=100,
                           train=TrainConfig(max_epochs=40, patience=6), **kw)


def _per_run(cfg: ReproduceConfig, n_runs: int) -> TrainConfig:
    if not cfg.quick:
        return cfg.train
    return dataclasses.replace(cfg.train, max_minutes=cfg.budget_minutes / max(n_runs, 1))


def table1(data: Path, cfg: ReproduceConfig, out: Path) -> dict[str, Any]:
    """Table I: every architecture × seeds; latency; Wilcoxon best vs runner-up."""
    from training.latency import onnx_latency, stream_step_latency, torch_latency
    from training.tables.figures import profile_figure, residual_histogram

    splits = load_splits(data)
    per_run = _per_run(cfg, len(cfg.archs) * cfg.seeds)
    rows: dict[str, Any] = {}
    figure_preds: dict[str, list[TrialPrediction]] = {}
    tasks = [Task(dataclasses.replace(per_run, arch=arch, seed=seed), windows_too=True)
             for arch in cfg.archs for seed in range(cfg.seeds)]
    done = iter(run_tasks(data, tasks, cfg))
    for arch in cfg.archs:
        runs = [next(done) for _ in range(cfg.seeds)]
        records = [d.rec for d in runs]
        figure_preds[architecture(arch).label] = runs[0].preds
        model = runs[0].model
        n_feat = len(splits.features)
        eager = torch_latency(model, per_run.T, n_feat, reps=cfg.latency_reps)
        ort_lat, ort_err = onnx_latency(model, per_run.T, n_feat, reps=cfg.latency_reps)
        row = {"label": architecture(arch).label, "params": records[0]["params"],
               "latency_ms": eager.p50_ms, "latency_ort_ms": ort_lat.p50_ms,
               "ort_max_abs_diff": ort_err, **summarise(records),
               "per_trial_rmse_mean": _trial_means(records), "runs": records,
               "field": _history_of(model, dataclasses.replace(per_run, arch=arch))}
        if architecture(arch).mode == "stream":
            row["stream_step_ms"] = stream_step_latency(model, n_feat).p50_ms
            wins = [r["windows"] for r in records]
            row["windows"] = {**summarise(wins), "per_trial_rmse_mean": _trial_means(wins)}
        rows[arch] = row
    ranked = sorted(rows, key=lambda a: rows[a]["rmse"]["mean"])
    best, second = ranked[0], ranked[1] if len(ranked) > 1 else ranked[0]
    doc: dict[str, Any] = {
        "rows": rows, "ranking": ranked,
        "wilcoxon": {"best": best, "runner_up": second, "n_trials": len(splits.val),
                     "p": wilcoxon_p(rows[best]["per_trial_rmse_mean"],
                                     rows[second]["per_trial_rmse_mean"])},
    }
    if "lstm" in rows:
        lw = rows["lstm"]["windows"]
        doc["stream_vs_windows"] = {
            "stream_rmse": rows["lstm"]["rmse"], "windows_rmse": lw["rmse"], "T": per_run.T,
            "p": wilcoxon_p(rows["lstm"]["per_trial_rmse_mean"], lw["per_trial_rmse_mean"])}
        residual_histogram(figure_preds[architecture("lstm").label], out / "residuals.png",
                           "LSTM (stream), validation")
    profile_figure(figure_preds, out / "profiles.png")
    return doc


def _history_of(model: Any, tcfg: TrainConfig) -> int | None:
    """Return how many past samples a model's output depends on (None = unbounded)."""
    mode = architecture(tcfg.arch).mode
    if mode == "conv":
        return int(model.receptive_field)
    return tcfg.T if mode == "window" else None


def table2(data: Path, cfg: ReproduceConfig, out: Path) -> dict[str, Any]:
    """Table II: the LSTM trained on 10–100 % of the training trials."""
    per_run = _per_run(cfg, len(cfg.fractions) * cfg.seeds)
    rows = []
    tasks = [Task(dataclasses.replace(per_run, arch="lstm", seed=seed),
                  split=(("train_fraction", frac), ("subset_seed", seed)))
             for frac in cfg.fractions for seed in range(cfg.seeds)]
    done = iter(run_tasks(data, tasks, cfg))
    for frac in cfg.fractions:
        records = []
        for _ in range(cfg.seeds):
            d = next(done)
            d.rec["n_train"] = d.n_train
            records.append(d.rec)
        rows.append({"fraction": frac, "trials": records[0]["n_train"], **summarise(records),
                     "runs": records})
    return {"rows": rows}


def table3(data: Path, cfg: ReproduceConfig, out: Path) -> dict[str, Any]:
    """Table III: the LSTM with each input modality removed."""
    per_run = _per_run(cfg, len(cfg.ablations) * cfg.seeds)
    rows = []
    tasks = [Task(dataclasses.replace(per_run, arch="lstm", seed=seed),
                  split=(("drop", ABLATIONS[name]),))
             for name in cfg.ablations for seed in range(cfg.seeds)]
    done = iter(run_tasks(data, tasks, cfg))
    for name in cfg.ablations:
        records = [next(done).rec for _ in range(cfg.seeds)]
        input_dim = len(select_features(ABLATIONS[name]))
        rows.append({"config": name, "input_dim": input_dim, **summarise(records),
                     "per_trial_rmse_mean": _trial_means(records), "runs": records})
    full = next((r for r in rows if r["config"] == "full"), None)
    for r in rows:
        if full is not None and r is not full:
            r["p_vs_full"] = wilcoxon_p(r["per_trial_rmse_mean"], full["per_trial_rmse_mean"])
    return {"rows": rows}


def table_window(data: Path, cfg: ReproduceConfig, out: Path) -> dict[str, Any]:
    """Beyond the paper: LSTM RMSE against the history length T it is trained and run with.

    For each T the LSTM is trained on segments of T samples from a zero state (loss on the
    last T/2 steps, so it learns with T/2…T samples of history) and scored on fresh
    windows of T; the stream-trained LSTM scored as a stream is the T = ∞ reference.
    """
    from training.tables.figures import curve_figure

    splits = load_splits(data)
    per_run = _per_run(cfg, (len(cfg.t_sweep) + 1) * cfg.seeds)
    rows = []
    for T in cfg.t_sweep:
        records = []
        for seed in range(cfg.seeds):
            tcfg = dataclasses.replace(
                per_run, arch="lstm", seed=seed, T=T, seg_len=T, burn_in=T // 2,
                chunk=T, stream_batch=max(16, 48_000 // T))
            res = train(splits, tcfg, progress=cfg.progress)
            preds = trial_predictions(res.model, splits.val, splits.norm, mode="window", T=T,
                                      stride=cfg.eval_stride)
            records.append({"seed": seed, **evaluate(preds)["pooled"],
                            "train_seconds": res.seconds})
        rows.append({"T": T, "seconds": T / 300.0, **summarise(records), "runs": records})
    stream = []
    for seed in range(cfg.seeds):
        rec, _, _ = run_one(splits, dataclasses.replace(per_run, arch="lstm", seed=seed),
                            eval_stride=cfg.eval_stride, progress=cfg.progress)
        stream.append(rec)
    doc: dict[str, Any] = {"rows": rows, "stream": summarise(stream)}
    curve_figure([r["T"] for r in rows], {
        "windows of T": [r["rmse"]["mean"] for r in rows],
        "stream (T = ∞)": [doc["stream"]["rmse"]["mean"]] * len(rows)}, out / "window_T.png",
        xlabel="history T, samples (300 Hz)", ylabel="validation RMSE, ADC",
        title="LSTM: RMSE against history length (simulated data)", logx=True)
    return doc


TABLES = {"1": table1, "2": table2, "3": table3, "window": table_window}


def reproduce(table: str, data: str | Path, out: str | Path, cfg: ReproduceConfig,
              command: str = "") -> dict[str, Any]:
    """Run one table, write table<N>.json and table<N>.md (and figures) under ``out``."""
    from physics.dataset import Dataset
    from training.tables.report import write_markdown

    if table not in TABLES:
        raise ValueError(f"unknown table {table!r}; expected one of {', '.join(TABLES)} or 4")
    data, out = Path(data), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = Dataset(data)
    start = time.perf_counter()
    doc = TABLES[table](data, cfg, out)
    doc.update({
        "table": table, "command": command, "data": str(data), "data_digest": ds.digest,
        "dataset_info": {k: v for k, v in ds.doc.items() if k != "trials"},
        "config": dataclasses.asdict(cfg), "wall_seconds": time.perf_counter() - start,
    })
    name = f"table{table}" if table.isdigit() else f"table_{table}"
    (out / f"{name}.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    write_markdown(doc, out / f"{name}.md")
    log.info("table %s written to %s in %.0f s", table, out, doc["wall_seconds"])
    return doc
