"""Swab trials with an effect added afterwards (simulated): named, and patched by the simulator.

Each case simulates trials directly (every default effect on), then changes the recorded
FSR channel with one effect written here from its physics — not with the simulator's own
switch, so the patch cannot simply switch back what was switched off — and diagnoses the
result against the swab replay with every default effect on. A case passes when the
effect is ranked first, the engine's held-out RMSE falls ≥ 20 % and the simulator patch
brings the replay ≥ 33 % closer to the recording (held-out blocks). One case per effect
the swab diagnosis can name.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from physics.discrepancy.diagnose import Diagnosis
from physics.trial import Trial

F64 = np.ndarray
Change = Callable[[pd.DataFrame], F64]
PATCH_CLOSER = 0.33  # the patched replay is at least this much closer (held-out RMSE)


def _stops(y: F64, radii: list[float]) -> list[F64]:
    """Return y − P_r[y] for each radius (rate-independent play operators)."""
    out = []
    for r in radii:
        p, col = float(y[0]), np.empty_like(y)
        for i, v in enumerate(y):
            p = min(max(p, v - r), v + r)
            col[i] = v - p
        out.append(col)
    return out


def _lowpass(y: F64, tau: float, dt: float) -> F64:
    """Return y through a first-order lag (exact for a held input)."""
    e, acc, out = float(np.exp(-dt / tau)), float(y[0]), np.empty_like(y)
    for i, v in enumerate(y):
        acc = e * acc + (1 - e) * v
        out[i] = acc
    return out


def _dt(f: pd.DataFrame) -> float:
    return float(np.median(np.diff(f["t"].to_numpy())))


def sensor_loop(f: pd.DataFrame) -> F64:
    """The FSR's own loop: its reading trails its load, by ±6 % of the reading.

    Normalised play operators of the reading (radii 5, 15 and 40 % of the trial's peak)
    averaged: the reading is 6 % low while the load rises and 6 % high while it falls,
    the ≈ 10 % loop an FSR datasheet gives; no load, no reading.
    """
    y = f["fsr"].to_numpy(dtype=float)
    radii = [r * (float(np.max(y)) or 1.0) for r in (0.05, 0.15, 0.4)]
    s = np.mean([c / r for c, r in zip(_stops(y, radii), radii, strict=True)], axis=0)
    return np.asarray(y * (1.0 - 0.06 * s))


def loss_loop(f: pd.DataFrame) -> F64:
    """A loss factor in the sponge: ±8 % of the force with the direction of the pressing.

    A normalised play operator of the penetration (radius 8 % of its range): 8 % more
    force while the sponge is pressed further, 8 % less while it recovers.
    """
    y, x = f["fsr"].to_numpy(dtype=float), f["gt_penetration"].to_numpy(dtype=float)
    r = 0.08 * (float(np.ptp(x)) or 1.0)
    return np.asarray(y * (1.0 + 0.08 * _stops(x, [r])[0] / r))


def material_loop(f: pd.DataFrame) -> F64:
    """A Jenkins element in the sponge: + while it is pressed further, − while it recovers."""
    y, x = f["fsr"].to_numpy(dtype=float), f["gt_penetration"].to_numpy(dtype=float)
    r = 0.08 * float(np.ptp(x))
    stop = _stops(x, [r])[0] / r
    return np.asarray(np.where(y > 0, y + 0.06 * float(np.max(y)) * stop, y))


def stiffening(f: pd.DataFrame) -> F64:
    """A spring that stiffens with depth: the force rises by 40 % at the deepest press."""
    y, x = f["fsr"].to_numpy(dtype=float), f["gt_penetration"].to_numpy(dtype=float)
    xm = float(np.max(x)) or 1.0
    return np.asarray(y * (1.0 + 0.4 * (np.maximum(x, 0.0) / xm) ** 2))


def relaxation(f: pd.DataFrame) -> F64:
    """A further Maxwell branch: the force overshoots each load change and decays (τ 3 s)."""
    y = f["fsr"].to_numpy(dtype=float)
    return np.asarray(np.maximum(y + 0.2 * (y - _lowpass(y, 3.0, _dt(f))), 0.0))


def lag(f: pd.DataFrame) -> F64:
    """A slower readout: a first-order lag of 60 ms."""
    return _lowpass(f["fsr"].to_numpy(dtype=float), 0.06, _dt(f))


def drift(f: pd.DataFrame) -> F64:
    """The readout's zero creeps up by 12 ADC over the trial."""
    t = f["t"].to_numpy(dtype=float)
    return np.asarray(f["fsr"].to_numpy(dtype=float) + 12.0 * (t - t[0]) / (np.ptp(t) or 1.0))


RAIL = 240.0  # ADC: below the peaks of the wood × standard trials (≈ 270–320 ADC)


def clip(f: pd.DataFrame) -> F64:
    """The amplifier's rail at RAIL ADC."""
    return np.asarray(np.minimum(f["fsr"].to_numpy(dtype=float), RAIL))


def play(f: pd.DataFrame) -> F64:
    """A loose seat: the reading follows its load only after ±15 ADC of play."""
    y = f["fsr"].to_numpy(dtype=float)
    held = y - _stops(y, [15.0])[0]
    return np.asarray(np.where(y > 0, np.maximum(held, 0.0), 0.0))


def threshold(f: pd.DataFrame) -> F64:
    """No reading below a turn-on level of 25 ADC, the level less that above it."""
    return np.asarray(np.maximum(f["fsr"].to_numpy(dtype=float) - 25.0, 0.0))


def friction(f: pd.DataFrame) -> F64:
    """Dry friction in the foam: 8 % more while the load rises, 8 % less while it falls."""
    y = f["fsr"].to_numpy(dtype=float)
    rate = np.gradient(_lowpass(y, 0.01, _dt(f)), _dt(f))
    scale = 0.05 * float(np.percentile(np.abs(rate), 95)) or 1.0
    return np.asarray(y * (1.0 + 0.08 * np.tanh(rate / scale)))


def gain(f: pd.DataFrame) -> F64:
    """A part 12 % less sensitive than the regime's (an FSR's spread)."""
    return np.asarray(0.88 * f["fsr"].to_numpy(dtype=float))


@dataclass(frozen=True)
class AfterCase:
    """One effect added to the recorded FSR channel afterwards."""

    name: str
    truth: str
    change: Change
    seeds: tuple[int, ...] = (3, 4)


AFTER_CASES: tuple[AfterCase, ...] = (
    AfterCase("hysteresis: the sensor's loop", "hysteresis", sensor_loop),
    AfterCase("hysteresis: a loss factor in the sponge", "hysteresis", loss_loop),
    AfterCase("hysteresis: a Jenkins element in the sponge (constant yield force)",
              "hysteresis", material_loop),
    AfterCase("stiffening spring", "nonlinear_stiffness", stiffening),
    AfterCase("relaxation: a further Maxwell branch", "viscoelastic_relaxation", relaxation),
    AfterCase("lag: a 60 ms readout", "sensor_lag", lag),
    AfterCase("drift: the zero creeps", "sensor_drift", drift),
    AfterCase("saturation: the amplifier's rail", "saturation", clip),
    AfterCase("play: a loose seat", "backlash", play),
    AfterCase("dead zone: a turn-on level", "dead_zone", threshold),
    AfterCase("friction in the foam", "coulomb_friction", friction),
    AfterCase("sensitivity 12 % low", "parameter_error", gain),
)


def after_trials(case: AfterCase, *, duration: float | None = None) -> list[Trial]:
    """Return the case's trials: simulated directly, then the FSR channel changed."""
    from physics.simulate import simulate_trial

    values = {} if duration is None else {"motion.duration": duration}
    out = []
    for s in case.seeds:
        trial = simulate_trial("wood", "standard", seed=s, overrides=values)
        frame = trial.frame.copy()
        frame["fsr"] = np.round(case.change(frame))  # still integer ADC counts
        out.append(Trial(frame=frame, meta=dict(trial.meta)))
    return out


@dataclass
class AfterOutcome:
    """What the diagnosis and the patch made of a case."""

    case: AfterCase
    ranked: list[str]
    before: float
    after: float
    patch: dict[str, object]
    seconds: float

    @property
    def named(self) -> bool:
        return self.ranked[0] == self.case.truth

    @property
    def improved(self) -> bool:
        return self.after < 0.8 * self.before

    @property
    def closer(self) -> float:
        """Return how much closer the patched replay is (1 − after / before, held out)."""
        b = float(str(self.patch["holdout_rmse_before"]))
        a = float(str(self.patch["holdout_rmse_after"]))
        return 1.0 - a / b if b > 0 else 0.0

    @property
    def passed(self) -> bool:
        return self.named and self.improved and self.closer >= PATCH_CLOSER


def run_after_case(case: AfterCase, *, duration: float | None = None) -> AfterOutcome:
    """Diagnose a case's changed trials against the swab replay, patch search included."""
    from physics.discrepancy.swab import diagnose_swab

    trials = after_trials(case, duration=duration)
    start = time.perf_counter()
    d: Diagnosis = diagnose_swab([Path(f"wood__standard_seed{s}") for s in case.seeds],
                                 measured="fsr", holdout=0.25, effects=None, overrides={},
                                 trials=trials)
    assert d.patch is not None  # diagnose_swab always searches
    return AfterOutcome(case=case, ranked=[f.effect for f in d.findings],
                        before=d.holdout_before, after=d.holdout_after, patch=d.patch,
                        seconds=time.perf_counter() - start)
