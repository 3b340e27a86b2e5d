"""What happens at reversals of the motion: play stands still, a lag's error grows with speed.

Two facts separate lost motion (backlash, a dead band) from a lagging sensor and from
friction, and both are read off the nominal residual and the measured signal directly:

* **width against speed** — the loop's half-width (the residual's mean on each branch,
  velocity sign removed) at slow and at fast speeds, on the decelerating part of each
  stroke. Play and friction give the same width at any speed; a first-order lag's error
  is τ·dF/dt, so it grows with speed.
* **standstill after reversals** — how far the measured output moves, per unit of the
  nominal ratio times the input's travel, over the first part of the travel after each
  reversal of the motion. Play: ≈ 0 (the output waits until the play is taken up). A lag
  keeps moving the old way for a moment and then follows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

BoolArray = NDArray[np.bool_]


def moving(prob: Problem, share: float = 0.05) -> BoolArray:
    """Return where the motion moves: |ẋ| above `share` of its 99.5th percentile."""
    speed = np.abs(prob.v)
    return np.asarray(speed > share * (float(np.percentile(speed, 99.5)) or 1.0))


def reversal_index(prob: Problem) -> list[int]:
    """Return the samples where the motion reverses (the sign of ẋ flips between moves)."""
    mv = moving(prob)
    out: list[int] = []
    for sl in prob.file_slices():
        sign = np.sign(prob.v[sl])
        last = 0.0
        for i in np.flatnonzero(mv[sl]):
            s = float(sign[i])
            if last and s != last:
                out.append(sl.start + int(i))
            last = s
    return out


def travel_since_reversal(prob: Problem) -> F64:
    """Return, per sample, the input's travel since the last reversal (inf before the first)."""
    out = np.full(prob.n, np.inf)
    revs = set(reversal_index(prob))
    dx = np.abs(np.diff(prob.x, prepend=prob.x[:1]))
    for sl in prob.file_slices():
        acc = np.inf
        for i in range(sl.start, sl.stop):
            acc = 0.0 if i in revs else acc + float(dx[i])
            out[i] = acc
    return out


@dataclass(frozen=True)
class SpeedWidth:
    """The loop's half-width at the slowest and the fastest third of the moving samples."""

    slow: float
    fast: float
    v_slow: float
    v_fast: float

    @property
    def growth(self) -> float:
        """Return how much the width grows from slow to fast (1: rate-independent)."""
        return self.fast / self.slow if self.slow > 0 else float("inf")

    @property
    def speed_ratio(self) -> float:
        return self.v_fast / self.v_slow if self.v_slow > 0 else float("inf")

    @property
    def rate_independent(self) -> bool:
        """Whether the width grows by less than a third of the speed's growth (in log)."""
        if not (np.isfinite(self.growth) and np.isfinite(self.speed_ratio)):
            return False
        return bool(np.log(max(self.growth, 1e-9)) < np.log(self.speed_ratio) / 3)


def width_by_speed(prob: Problem, r0: F64, settle: float = 0.0) -> SpeedWidth | None:
    """Return the loop's half-width by speed, skipping `settle` of travel after reversals.

    Only the decelerating part of each stroke is used (from its fastest point to the next
    reversal): there the play has long been taken up, so its width is at its plateau at
    every speed, while a lag's error falls with the speed towards the reversal.
    """
    mv = moving(prob) & (prob.v * prob.a <= 0)
    if settle > 0:
        mv &= travel_since_reversal(prob) >= settle
    if np.count_nonzero(mv) < 30:
        return None
    r = r0 - float(np.mean(r0[mv]))
    speed = np.abs(prob.v[mv])
    signed = r[mv] * np.sign(prob.v[mv])
    lo, hi = np.quantile(speed, [1 / 3, 2 / 3])
    slow, fast = speed <= lo, speed >= hi
    if not (np.any(slow) and np.any(fast)):
        return None
    return SpeedWidth(slow=abs(float(np.mean(signed[slow]))),
                      fast=abs(float(np.mean(signed[fast]))),
                      v_slow=float(np.mean(speed[slow])), v_fast=float(np.mean(speed[fast])))


def standstill(prob: Problem, ratio: float, travel: float) -> float | None:
    """Return the median output move per ratio × input move over `travel` after reversals.

    0 means the output stood still while the input crossed the play; 1 means it followed
    at once. None when the data hold no reversal with that much travel after it.
    """
    if ratio == 0 or travel <= 0:
        return None
    out = []
    revs = reversal_index(prob)
    ends = {sl.start: sl.stop for sl in prob.file_slices()}
    stops = sorted(ends.values())
    for i in revs:
        stop = next(s for s in stops if s > i)
        gone = np.cumsum(np.abs(np.diff(prob.x[i:stop])))
        j = int(np.searchsorted(gone, travel))
        if j >= len(gone) or j < 2:
            continue
        dx = float(prob.x[i + j] - prob.x[i])
        if abs(dx) < 0.5 * travel:
            continue
        out.append(float(prob.y[i + j] - prob.y[i]) / (ratio * dx))
    return float(np.median(out)) if out else None
