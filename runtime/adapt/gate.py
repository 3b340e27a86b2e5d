"""Validation-gated adaptation: fit on all support trials, keep the fit only if CV says so.

``adapt_context`` is the project's one adapter: leave-one-trial-out cross-validation
scores z-only and z + readout fits against z₀ and the revision served now, and
``_decide`` accepts a fit only when it beats them by the margin.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from physics.trial import Trial
from runtime.adapt.fit import fit_context
from runtime.adapt.modes import (
    CV_TOL,
    DEFAULT_MARGIN,
    DEFAULT_MODE,
    FIT_MODES,
    MODES,
    AdaptationError,
    AdaptConfig,
    Encoding,
    FitMode,
    Mode,
)
from runtime.adapt.support import Support, combine, encode_each, labelled_count
from runtime.head_np import F64, FilmHead
from runtime.onnx_runtime import Runtime
from signals.swab import label_unit

log = logging.getLogger(__name__)

Decision = Literal["accepted", "rejected"]


@dataclass(frozen=True)
class Candidate:
    """The revision served now: its z, own readout (if any) and the trials it was fitted on."""

    z: F64
    readout: tuple[F64, float] | None = None
    support_digests: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Validation:
    """Leave-one-trial-out RMSE (label unit) of every candidate, pooled over held-out samples.

    ``z0`` is fitted on nothing here, so its RMSE on all support samples is out of sample.
    ``z`` and ``z_readout`` come from K fits that each leave one trial out and are scored
    on it. ``current`` is the served revision scored on the ``current_trials`` support
    trials it was *not* fitted on (all of them if it was fitted on all: then it is in
    sample, which only makes the gate stricter); ``new_on_current_trials`` is the chosen
    fit's held-out RMSE on those same trials, so the two are compared like for like.
    None: not available (no current revision, or fewer than two trials).
    """

    z0: float
    current: float | None
    z: float | None
    z_readout: float | None
    folds: int
    margin: float
    current_trials: int = 0
    new_on_current_trials: float | None = None

    def of(self, mode: FitMode) -> float | None:
        """Return the cross-validated RMSE of one fit mode."""
        return self.z if mode == "z" else self.z_readout

    def as_dict(self) -> dict[str, float | int | None]:
        """Return the figures as stored with the job and the revision (JSON)."""
        return {"z0": self.z0, "current": self.current, "z": self.z,
                "z+readout": self.z_readout, "folds": self.folds, "margin": self.margin,
                "current_trials": self.current_trials,
                "new_on_current_trials": self.new_on_current_trials}


@dataclass(frozen=True)
class AdaptationOutcome:
    """What one gated adaptation produced: the figures, the decision and the fitted context."""

    decision: Decision
    reason: str
    requested: Mode
    mode: FitMode  # the fit mode chosen (``requested`` unless it was "auto")
    validation: Validation
    z: tuple[float, ...]
    readout: tuple[tuple[float, ...], float] | None
    rmse_before: float  # in-sample support RMSE [ADC] under z₀ (what the job showed before)
    rmse_after: float  # in-sample support RMSE [ADC] of the fit on all support trials
    n_rows: int
    seconds: float

    @property
    def accepted(self) -> bool:
        """Return whether the new revision may become current."""
        return self.decision == "accepted"

    def readout_dict(self) -> dict[str, Any] | None:
        """Return the readout as the context bank stores it (``{"w": [...], "b": ...}``)."""
        if self.readout is None:
            return None
        return {"w": list(self.readout[0]), "b": self.readout[1]}


def _pooled_rmse(residuals: Sequence[F64]) -> float:
    pooled = np.concatenate(list(residuals))
    return float(np.sqrt(np.mean(pooled ** 2)))


def _loo_residuals(head: FilmHead, parts: Sequence[Support], cfgs: dict[FitMode, AdaptConfig]
                   ) -> dict[FitMode, list[F64]]:
    """Fit on all trials but one, per fit mode; return the held-out trials' residuals."""
    residuals: dict[FitMode, list[F64]] = {m: [] for m in FIT_MODES}
    for i, held in enumerate(parts):
        train = combine([p for j, p in enumerate(parts) if j != i])
        for mode in FIT_MODES:
            fit = fit_context(head, train, cfgs[mode])
            residuals[mode].append(held.y_adc - head.predict(held.features, fit.z, fit.readout))
    return residuals


def _decide(val: Validation, mode: FitMode, k: int, unit: str = "ADC"
            ) -> tuple[Decision, str]:
    """Accept only a fit whose CV RMSE beats z₀ and the current revision by the margin."""
    new = val.of(mode)
    if new is None:
        return "rejected", (f"leave-one-trial-out validation needs at least 2 support "
                            f"trials; got {k}")
    keep = 1.0 - val.margin
    words = [f"cross-validated RMSE {new:.2f} {unit} ({mode}) vs z₀ {val.z0:.2f} "
             f"(needs ≤ {keep * val.z0:.2f})"]
    ok = new <= keep * val.z0
    if val.current is not None and val.new_on_current_trials is not None:
        ok = ok and val.new_on_current_trials <= keep * val.current
        where = (f"the {val.current_trials} trial(s) it was not fitted on"
                 if val.current_trials < val.folds else "these trials")
        words.append(f"{val.new_on_current_trials:.2f} vs the current revision "
                     f"{val.current:.2f} on {where} (needs ≤ {keep * val.current:.2f})")
    verdict = "; ".join(words) + f"; margin {val.margin:.0%}"
    return ("accepted" if ok else "rejected"), verdict


def adapt_context(rt: Runtime, trials: Sequence[Trial], *, mode: Mode = DEFAULT_MODE,
                  encoding: Encoding = "stream", current: Candidate | None = None,
                  digests: Sequence[str] = (), margin: float = DEFAULT_MARGIN,
                  gate: bool = True, cfg: AdaptConfig | None = None) -> AdaptationOutcome:
    """Fit a context on all support trials and decide, by leave-one-trial-out CV, if it is used.

    The project's one adapter: the job runner, ``tipforce contexts readapt`` and the demo
    call it. Features are encoded once per trial (they do not depend on the context), so
    cross-validation costs 2·K small L-BFGS fits on cached features, not K encoder passes.
    ``mode="auto"`` takes z + readout only when its CV RMSE beats z-only's by the margin
    (the extra parameters must earn their place), else z-only. ``digests`` name the
    trials (same order) so the current revision is scored on trials it was not fitted on.
    ``gate=False`` still measures everything but accepts every fit (the behaviour before
    the gate; for labs that validate elsewhere, and for tests of other properties).
    """
    if mode not in MODES:
        raise AdaptationError(f"unknown adaptation mode {mode!r}; expected one of {MODES}")
    if not 0.0 <= margin < 1.0:
        raise AdaptationError(f"margin must be in [0, 1); got {margin}")
    if not trials:
        raise AdaptationError("adaptation needs at least one labelled support trial")
    if digests and len(digests) != len(trials):
        raise AdaptationError(f"got {len(digests)} digests for {len(trials)} trials")
    start = time.perf_counter()
    base = replace(cfg or AdaptConfig(), k=len(trials), encoding=encoding)
    label = rt.spec.signals.label.name
    total = labelled_count(trials, label)
    stride = max(1, math.ceil(total / base.max_rows)) if base.max_rows else 1
    parts = encode_each(rt, trials, base, stride=stride)
    for i, part in enumerate(parts):
        if len(part.y_adc) == 0:
            raise AdaptationError(f"support trial {i} has no labelled samples (`{label}` column)")
    head, everything = rt.head, combine(parts)
    cfgs = {m: replace(base, mode=m) for m in FIT_MODES}
    # The 2·K fold fits stop at a looser tolerance: their held-out RMSE moves in the 4th
    # digit (measured on the synthetic benchmark: 55.307 vs 55.341 ADC) for 2-3× fewer
    # evaluations. The served fit below keeps cfg.tol.
    fold_cfgs = {m: replace(c, tol=max(c.tol, CV_TOL)) for m, c in cfgs.items()}
    loo = _loo_residuals(head, parts, fold_cfgs) if len(parts) >= 2 else {}
    cv = {m: _pooled_rmse(r) for m, r in loo.items()}
    chosen: FitMode
    if mode != "auto":
        chosen = mode
    else:
        chosen = ("z+readout" if loo and cv["z+readout"] <= (1.0 - margin) * cv["z"]
                  else "z")
    current_rmse = new_on_current = None
    fresh: list[int] = []
    if current is not None:
        fresh = [i for i, d in enumerate(digests) if d not in current.support_digests]
        fresh = fresh or list(range(len(parts)))  # all seen: in sample (stricter)
        current_rmse = _pooled_rmse([
            parts[i].y_adc - head.predict(parts[i].features, current.z, current.readout)
            for i in fresh])
        if loo:
            new_on_current = _pooled_rmse([loo[chosen][i] for i in fresh])
    z0_rmse = _pooled_rmse([everything.y_adc - head.predict(everything.features,
                                                            np.asarray(head.z0), None)])
    val = Validation(z0=z0_rmse, current=current_rmse, z=cv.get("z"),
                     z_readout=cv.get("z+readout"), folds=len(parts), margin=margin,
                     current_trials=len(fresh), new_on_current_trials=new_on_current)
    final = fit_context(head, everything, cfgs[chosen])
    schema = rt.spec.signals
    unit = label_unit(schema)  # the swab's reasons read as before
    decision, reason = _decide(val, chosen, len(parts), unit)
    if not gate:
        decision, reason = "accepted", f"gate off (would have been {decision}): {reason}"
    readout = ((tuple(float(v) for v in final.readout[0]), float(final.readout[1]))
               if final.readout is not None else None)
    out = AdaptationOutcome(
        decision=decision, reason=reason, requested=mode, mode=chosen, validation=val,
        z=tuple(float(v) for v in final.z), readout=readout, rmse_before=val.z0,
        rmse_after=final.support_rmse, n_rows=final.n_rows,
        seconds=time.perf_counter() - start)
    log.info("gated adaptation (%s → %s, K=%d): %s — %s in %.3f s", mode, chosen, len(parts),
             decision, reason, out.seconds)
    return out
