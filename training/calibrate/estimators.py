"""The estimators ``tipforce calibrate`` compares, each scored on held-out real trials.

A backbone is an exported ONNX artifact set run by the torch-free runtime (what the
server runs); adaptations go through the product's one adapter, the gated
``runtime.adapt.adapt_context`` (leave-one-trial-out CV picks z or z + readout, and a fit
that does not beat z₀ by the margin is not served), so every "adapted" row is what the
service would serve after an upload of the same support trials.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from physics.trial import Trial
from runtime.adapt import AdaptConfig, adapt_context
from runtime.adapt.fit import fit_context
from runtime.adapt.support import Support, combine, encode_each
from runtime.head_np import F64
from runtime.onnx_runtime import Runtime

SIM_ROWS_PER_TRIAL = 400  # labelled rows kept per trial when z is fitted on simulated trials


@dataclass
class Context:
    """A context for one backbone: z, an optional readout, and how it came about."""

    z: F64
    readout: tuple[F64, float] | None = None
    note: str = "z₀"
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class Scored:
    """One row: a backbone and a context, with its held-out RMSE and its predictions."""

    name: str
    test_rmse: float  # ADC, pooled over the held-out real trials' samples
    per_trial: list[float]
    predictions: list[F64]  # per held-out trial, ADC
    note: str
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    def as_row(self) -> dict[str, Any]:
        return {"name": self.name, "test_rmse": round(self.test_rmse, 4),
                "per_trial_rmse": [round(v, 4) for v in self.per_trial], "how": self.note,
                "seconds": round(self.seconds, 2), **self.info}


def z0(rt: Runtime, note: str = "z₀") -> Context:
    return Context(np.asarray(rt.head.z0, dtype=np.float64), note=note)


def gated(rt: Runtime, support: Sequence[Trial], what: str) -> Context:
    """Adapt on the support trials as the service does; z₀ where the gate refuses.

    ``info["cv_rmse"]`` is the gate's own out-of-sample figure for what it serves: the
    leave-one-trial-out RMSE of the chosen fit, or z₀'s RMSE on the support trials.
    """
    out = adapt_context(rt, list(support), mode="auto")
    val = out.validation
    info: dict[str, Any] = {"decision": out.decision, "mode": out.mode, "reason": out.reason}
    if not out.accepted:
        info["cv_rmse"] = val.z0
        return Context(np.asarray(rt.head.z0, dtype=np.float64),
                       note=f"{what}: the gate refused the fit, z₀ served", info=info)
    info["cv_rmse"] = val.of(out.mode)
    readout = (None if out.readout is None
               else (np.asarray(out.readout[0], dtype=np.float64), float(out.readout[1])))
    return Context(np.asarray(out.z, dtype=np.float64), readout,
                   note=f"{what}: gated adaptation ({out.mode})", info=info)


def _parts(rt: Runtime, trials: Sequence[Trial]) -> list[Support]:
    cfg = AdaptConfig(max_rows=0)
    out = []
    for t in trials:
        n = int(t.frame[rt.spec.signals.label.name].notna().sum())
        out += encode_each(rt, [t], cfg, stride=max(1, n // SIM_ROWS_PER_TRIAL))
    return out


def _fit(rt: Runtime, parts: Sequence[Support]) -> tuple[F64, tuple[F64, float] | None]:
    cfg = AdaptConfig(k=len(parts), mode="z+readout", max_rows=0)
    res = fit_context(rt.head, combine(list(parts)), cfg)
    return res.z, res.readout


def fitted_on(rt: Runtime, trials: Sequence[Trial], real: Sequence[Trial] = (), *,
              what: str = "calibrated") -> Context:
    """Fit z + readout on simulated trials (and real ones, each trial weighted alike)."""
    z, readout = _fit(rt, _parts(rt, trials) + _parts(rt, real))
    note = f"z + readout fitted on {len(trials)} {what} simulated trials"
    if real:
        note += f" and the {len(real)} real support trials"
    return Context(z, readout, note=note)


def score(name: str, rt: Runtime, ctx: Context, test: Sequence[Trial], *, started: float
          ) -> Scored:
    """Stream every held-out trial from a zero state under the context; RMSE in ADC."""
    parts = encode_each(rt, list(test), AdaptConfig(max_rows=0))
    preds = [rt.head.predict(p.features, ctx.z, ctx.readout) for p in parts]
    errs = [p.y_adc - pr for p, pr in zip(parts, preds, strict=True)]
    pooled = np.concatenate(errs)
    return Scored(name=name, test_rmse=float(np.sqrt(np.mean(pooled ** 2))),
                  per_trial=[float(np.sqrt(np.mean(e ** 2))) for e in errs], predictions=preds,
                  note=ctx.note, seconds=time.perf_counter() - started, info=ctx.info)


@dataclass
class Trained:
    """A backbone trained here: its runtime and how the training went."""

    runtime: Runtime
    info: dict[str, Any]


def train_backbone(train: Sequence[Trial], val: Sequence[Trial], out: Path, *, epochs: int,
                   seed: int, window: int, names: tuple[str, str] = ("train", "val")
                   ) -> Trained:
    """Train the FiLM LSTM (the served recipe) on trials, export it, load its runtime."""
    import hashlib

    from training.data import Normalisation, Splits, prepare, raw_arrays, select_features
    from training.export import export_artifacts
    from training.film_train import film_recipe, pretrain_film, val_mse

    features = select_features()
    arrays = [raw_arrays(t, features) for t in train]
    norm = Normalisation.fit([a[0] for a in arrays], [a[1] for a in arrays])
    digest = hashlib.sha256("|".join(str(t.meta.get("trial_id", i))
                                     for i, t in enumerate(train)).encode()).hexdigest()
    splits = Splits(
        train=prepare(list(train), [f"{names[0]}{i}" for i in range(len(train))], features, norm),
        val=prepare(list(val), [f"{names[1]}{i}" for i in range(len(val))], features, norm),
        norm=norm, features=features, digest=digest,
        context={"surface": train[0].surface, "tool": train[0].tool})
    # A fixed epoch count (early stopping may end it sooner), never a wall-clock budget:
    # under a busy machine a 3-minute budget gave 9 epochs and 11.46 ADC, alone 13 and 9.04.
    settings: dict[str, Any] = {"max_epochs": epochs, "seed": seed, "threads": 2}
    began = time.perf_counter()
    model, history = pretrain_film(splits, film_recipe(**settings))
    seconds = time.perf_counter() - began
    export_artifacts(model, splits.norm, out, window=window, feature_names=list(features),
                     source={"arch": "lstm_film", "data_digest": digest})
    val_rmse = float(np.sqrt(val_mse(model, splits.val)) * norm.y_std)
    info = {"epochs": len(history), "train_seconds": round(seconds, 1),
            "train_trials": len(train), "val_trials": len(val), "val_rmse": round(val_rmse, 3)}
    return Trained(Runtime(out), info)
