"""The nominal simulator's own physical parameters, estimated from recordings by replay.

Before any missing effect is named, the parameters the simulator already has — the
sponge's stiffness, the stem's lateral stiffness and damping, the surface's friction and
compliance — are fitted to the recordings: a wrong value of one of them leaves a
residual that an added effect would otherwise absorb (a 40 % softer sponge reads as an
FSR gain error on the FSR alone). The score is the replay's error summed over several
channels, each divided by the recording's own spread, so that a parameter of the contact
has to fit the wrist's force as well as the FSR's reading; a pure FSR gain cannot.

Forward selection over ``PHYSICAL``: each parameter by the patch search's bounded
one-dimensional fit (``fit_strength``: a coarse log grid, then golden steps) over its
regime range widened ×0.25 … ×3; a value is kept only if it cuts the score by its
threshold, and one outside the literature range is flagged.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from physics.discrepancy.swab_patch import fit_strength
from physics.discrepancy.swab_replay import nominal_effects, replay
from physics.params import ParamSpec, load_regime
from physics.trial import Trial

#: The physical parameters calibrated, in search order (the contact's largest first).
PHYSICAL: tuple[str, ...] = ("sponge.k1", "sponge.relax_slow", "sponge.tau_slow",
                             "tool.k_lat", "tool.damping_ratio", "friction.mu",
                             "surface.stiffness")
#: Channels scored: the FSR and the wrist's normal and tangential force.
SCORED: tuple[str, ...] = ("fsr", "fz", "fx")
WIDEN = (0.25, 3.0)  # as the patch search's: a real part can sit outside the estimate
MIN_GAIN = 0.05  # a parameter must cut the multi-channel score by 5 %
FIT_FILES = 4  # recordings the search replays (spread over the set)


@dataclass(frozen=True)
class ParameterFit:
    """One physical parameter: nominal and calibrated values, and what it bought."""

    name: str
    nominal: float
    calibrated: float
    score_before: float
    score_after: float
    kept: bool
    outside_range: bool
    range: tuple[float, float]

    @property
    def gain(self) -> float:
        """Return the share of the score the fitted value removed (kept or not)."""
        return 1.0 - self.score_after / self.score_before if self.score_before else 0.0

    def as_dict(self) -> dict[str, object]:
        out = asdict(self)
        out["range"] = list(self.range)
        return out


def _spread(recs: Sequence[Trial], channel: str) -> float:
    y = np.concatenate([r.frame[channel].to_numpy(np.float64) for r in recs])
    return float(np.std(y[np.isfinite(y)])) or 1.0


def replay_score(recs: Sequence[Trial], *, effects: str | None, overrides: Mapping[str, float],
                 channels: Sequence[str] = SCORED) -> float:
    """Return Σ over channels of the replay's RMSE / the recordings' spread."""
    spreads = {c: _spread(recs, c) for c in channels}
    total = {c: 0.0 for c in channels}
    count = {c: 0 for c in channels}
    for rec in recs:
        sim = replay(rec, effects=nominal_effects(effects), overrides=overrides)
        for c in channels:
            d = rec.frame[c].to_numpy(np.float64) - sim.frame[c].to_numpy(np.float64)
            d = d[np.isfinite(d)]
            total[c] += float(d @ d)
            count[c] += len(d)
    return float(sum(np.sqrt(total[c] / max(count[c], 1)) / spreads[c] for c in channels))


def fit_parameters(recs: Sequence[Trial], *, effects: str | None = None,
                   overrides: Mapping[str, float] | None = None,
                   names: Sequence[str] = PHYSICAL, channels: Sequence[str] = SCORED,
                   min_gain: Mapping[str, float] | None = None,
                   say: Callable[[str], None] | None = None) -> list[ParameterFit]:
    """Fit the physical parameters by forward selection; return the kept, then the rest.

    Each round searches every parameter not yet kept from the current values and keeps
    the one whose gain most exceeds ``min_gain[name]`` (default ``MIN_GAIN``); it stops
    when none does. Calibrate passes what the same search gains on the nominal
    simulator's own trials plus ``MIN_GAIN``, so the nominal's trial-to-trial variation
    buys nothing. A greedy order matters: a softer sponge also explains part of a
    relaxation, so the parameter that explains most goes first.
    """
    if not recs:
        raise ValueError("fit_parameters needs at least one recording")
    channels = [c for c in channels if all(c in r.frame.columns for r in recs)]
    picks = sorted({int(k) for k in np.linspace(0, len(recs) - 1, min(FIT_FILES, len(recs)))})
    subset = [recs[k] for k in picks]
    regime = load_regime(subset[0].surface, subset[0].tool)
    current = dict(overrides or {})
    score = replay_score(subset, effects=effects, overrides=current, channels=channels)
    need = {n: (min_gain or {}).get(n, MIN_GAIN) for n in names}
    todo = [n for n in names if n in regime.specs and regime.specs[n].value != 0.0]
    kept: list[ParameterFit] = []
    last: dict[str, ParameterFit] = {}
    while todo:
        for name in todo:
            if say:
                say(f"parameter search: {name} (round {len(kept) + 1})")
            last[name] = _search(subset, regime.specs[name], name, current, score,
                                 effects=effects, channels=channels)
        best = max(todo, key=lambda n: last[n].gain - need[n])
        if last[best].gain <= need[best]:
            break
        fit = replace(last[best], kept=True)
        kept.append(fit)
        current[best] = fit.calibrated
        score = fit.score_after
        todo.remove(best)
    return kept + [last[n] for n in todo if n in last]


def _search(subset: Sequence[Trial], spec: ParamSpec, name: str, current: Mapping[str, float],
            score: float, *, effects: str | None, channels: Sequence[str]) -> ParameterFit:
    lo = spec.lo if spec.lo is not None else spec.value
    hi = spec.hi if spec.hi is not None else spec.value

    def at(v: float) -> float:
        return replay_score(subset, effects=effects,
                            overrides={**current, name: float(f"{v:.4g}")}, channels=channels)

    value, best = fit_strength(at, WIDEN[0] * min(lo, spec.value),
                               WIDEN[1] * max(hi, spec.value), log=True)
    value = float(f"{value:.4g}")
    return ParameterFit(name=name, nominal=float(spec.value), calibrated=value,
                        score_before=score, score_after=best, kept=False,
                        outside_range=not lo <= value <= hi, range=(float(lo), float(hi)))


def kept_values(fits: Sequence[ParameterFit]) -> dict[str, float]:
    """Return the calibrated values that were kept, as ``--set`` overrides."""
    return {f.name: f.calibrated for f in fits if f.kept}
