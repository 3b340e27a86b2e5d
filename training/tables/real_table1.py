"""Table I on recorded data of any signal schema: five architectures, a linear baseline, ablations.

On the base condition of a recorded dataset (the regime with ``train``/``val`` trials; for
the instrument rig the stratified split of ``tipforce import mis-tool --base``), every
architecture is trained with the shared recipe for each seed and scored on the held-out
``val`` trials as it is served (the LSTM as a stream from a zero state). Beside them:

* linear least squares on the same inputs with a short input history (lags), the
  cheapest estimator a practitioner would fit;
* an input ablation of the LSTM: each channel group of the schema removed, and each alone
  (for the instrument: motor current only, as a clinical da Vinci has, against current +
  the input torque sensor);
* a published reference figure when the dataset names one (shown, never computed here).

Every figure is measured in this run on real recordings; the report says so.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from physics.dataset import Dataset
from training.data import Splits, TrialData, load_splits, select_features
from training.metrics import TrialPrediction, evaluate, wilcoxon_p
from training.models import TABLE1, architecture
from training.tables.runs import Task, _trial_means, run_tasks, summarise
from training.trainer import TrainConfig

log = logging.getLogger(__name__)

#: Published results on a dataset, by schema name: (label, value, unit, source).
PUBLISHED = {"mis-tool": ("O'Neill, Stephens, Kowalewski, RA-L 2018 (motor-current "
                          "surrogates, their own protocol)", 4.42, "mN·m")}


@dataclass
class RealTable1Config:
    """What a real-data Table I run does (recorded in table1.json)."""

    seeds: int = 5
    archs: tuple[str, ...] = TABLE1
    train: TrainConfig = field(default_factory=lambda: TrainConfig(
        T=100, labels_per_window=100, max_epochs=30, windows_per_epoch=5000, patience=6))
    lags: tuple[int, ...] = (1, 10, 50)  # linear baseline histories, in samples
    ridge: float = 1e-6  # relative ridge of the linear baseline (keeps it well posed)
    ablations: bool = True
    ablation_seeds: int | None = 3  # None: as many as `seeds` (each ablation is 5 more runs)
    latency_reps: int = 200
    jobs: int = 1
    progress: bool = False
    eval_stride: int = 1


def lagged(x: np.ndarray, lags: int) -> np.ndarray:
    """Return [x_t, x_{t-1}, …, x_{t-lags+1}, 1] per sample (edge-padded at the start)."""
    pad = np.concatenate([np.repeat(x[:1], lags - 1, axis=0), x])
    cols = [pad[lags - 1 - k: len(pad) - k] for k in range(lags)]
    return np.column_stack([*cols, np.ones(len(x))])


def linear_baseline(splits: Splits, lags: int, ridge: float) -> tuple[dict[str, Any],
                                                                        list[TrialPrediction]]:
    """Fit ridge-regularised least squares on lagged inputs; score it on the val trials."""
    def design(tr: TrialData) -> tuple[np.ndarray, np.ndarray]:
        a = lagged(tr.x.astype(np.float64), lags)
        keep = np.isfinite(tr.y)
        return a[keep], tr.y[keep].astype(np.float64)

    parts = [design(tr) for tr in splits.train]
    a = np.concatenate([p[0] for p in parts])
    b = np.concatenate([p[1] for p in parts])
    gram = a.T @ a
    gram += ridge * np.trace(gram) / len(gram) * np.eye(len(gram))
    w = np.linalg.solve(gram, a.T @ b)
    preds = []
    for tr in splits.val:
        t = tr.labelled
        p = lagged(tr.x.astype(np.float64), lags)[t] @ w
        preds.append(TrialPrediction(tr.name, t, len(tr), tr.y_adc[t], splits.norm.adc(p),
                                     tr.meta))
    ev = evaluate(preds)
    rec = {"lags": lags, "history_s": lags / splits.schema.sample_rate_hz, **ev["pooled"],
           "per_trial_rmse": [t["rmse"] for t in ev["per_trial"]], "params": int(w.size)}
    return rec, preds


def ablation_sets(splits: Splits) -> list[tuple[str, tuple[str, ...]]]:
    """Return (name, groups dropped) per ablation: each group removed, and each alone."""
    groups = list(splits.schema.groups())
    out: list[tuple[str, tuple[str, ...]]] = []
    for g in groups:
        out.append((f"without {g}", (g,)))
    if len(groups) > 2:
        for g in groups:
            out.append((f"{g} only", tuple(o for o in groups if o != g)))
    return out


def _latency(model: Any, arch: str, T: int, n_feat: int, reps: int) -> dict[str, float]:
    from training.latency import onnx_latency, stream_step_latency, torch_latency

    eager = torch_latency(model, T, n_feat, reps=reps)
    ort_lat, ort_err = onnx_latency(model, T, n_feat, reps=reps)
    out = {"latency_ms": eager.p50_ms, "latency_ort_ms": ort_lat.p50_ms,
           "ort_max_abs_diff": ort_err}
    if architecture(arch).mode == "stream":
        out["stream_step_ms"] = stream_step_latency(model, n_feat).p50_ms
    return out


def table1_real(data: Path, cfg: RealTable1Config, out: Path) -> dict[str, Any]:
    """Run Table I on a recorded dataset; return the document written as table1.json."""
    from training.tables.real_figures import trial_figure

    splits = load_splits(data)
    unit = splits.schema.label.unit
    tasks = [Task(dataclasses.replace(cfg.train, arch=arch, seed=seed))
             for arch in cfg.archs for seed in range(cfg.seeds)]
    ablations = ablation_sets(splits) if cfg.ablations else []
    ab_seeds = cfg.seeds if cfg.ablation_seeds is None else cfg.ablation_seeds
    tasks += [Task(dataclasses.replace(cfg.train, arch="lstm", seed=seed),
                   split=(("drop", drop),)) for _, drop in ablations for seed in range(ab_seeds)]
    start = time.perf_counter()
    done = iter(run_tasks(data, tasks, cfg))
    rows: dict[str, Any] = {}
    figure: dict[str, list[TrialPrediction]] = {}
    for arch in cfg.archs:
        runs = [next(done) for _ in range(cfg.seeds)]
        records = [d.rec for d in runs]
        figure[architecture(arch).label] = runs[0].preds
        rows[arch] = {"label": architecture(arch).label, "params": records[0]["params"],
                      **_latency(runs[0].model, arch, cfg.train.T, len(splits.features),
                                 cfg.latency_reps),
                      **summarise(records), "per_trial_rmse_mean": _trial_means(records),
                      "train_seconds": summarise(records, ("train_seconds",)),
                      "runs": records}
    ablation_rows = []
    full = rows.get("lstm")
    for name, drop in ablations:
        records = [next(done).rec for _ in range(ab_seeds)]
        feats = select_features(drop, splits.schema)
        row = {"config": name, "drop": list(drop), "channels": feats, **summarise(records),
               "per_trial_rmse_mean": _trial_means(records), "runs": records}
        if full is not None:
            row["p_vs_full"] = wilcoxon_p(row["per_trial_rmse_mean"], full["per_trial_rmse_mean"])
        ablation_rows.append(row)
    linear = []
    for lags in cfg.lags:
        rec, preds = linear_baseline(splits, lags, cfg.ridge)
        linear.append(rec)
        figure[f"linear LS, {lags} lag(s)"] = preds
    ranked = sorted(rows, key=lambda a: rows[a]["rmse"]["mean"])
    best, second = ranked[0], ranked[1] if len(ranked) > 1 else ranked[0]
    doc: dict[str, Any] = {
        "kind": "real", "schema": splits.schema.to_dict(), "context": splits.context,
        "unit": unit, "n_train": len(splits.train), "n_val": len(splits.val),
        "rows": rows, "ranking": ranked, "linear": linear, "ablations": ablation_rows,
        "wilcoxon": {"best": best, "runner_up": second, "n_trials": len(splits.val),
                     "p": wilcoxon_p(rows[best]["per_trial_rmse_mean"],
                                     rows[second]["per_trial_rmse_mean"])},
        "published": PUBLISHED.get(splits.schema.name),
        "training_seconds_total": time.perf_counter() - start,
    }
    trial_figure(figure, splits, out / "val_trial.png", unit=unit)
    return doc


def run_real_table1(data: str | Path, out: str | Path, cfg: RealTable1Config, *,
                    command: str = "") -> dict[str, Any]:
    """Run Table I on a recorded dataset and write table1.json, table1.md and figures."""
    from training.tables.real_report import write_table1

    data, out = Path(data), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = Dataset(data)
    start = time.perf_counter()
    doc = table1_real(data, cfg, out)
    doc.update({"table": "1", "command": command, "data": str(data), "data_digest": ds.digest,
                "config": dataclasses.asdict(cfg), "wall_seconds": time.perf_counter() - start})
    (out / "table1.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    write_table1(doc, out / "table1.md")
    log.info("real-data Table I written to %s in %.0f s", out, doc["wall_seconds"])
    return doc
