"""Locate the mismatch: per-channel error and the time segments where its energy sits.

Samples are tagged with a motion phase (from the recording or the replay when known,
otherwise from the kinematics: sliding, reversal, hold) and a state (sign of velocity,
load level). Windows of one tag are merged into segments; the segments that hold the
most residual energy are reported with their share of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64


@dataclass
class Segment:
    """A time segment of one file with its tag and share of the residual energy."""

    file: str
    t_start: float
    t_end: float
    phase: str
    share: float
    density: float  # mean squared residual in the segment / overall mean


def kinematic_tags(prob: Problem, load: F64) -> NDArray[np.str_]:
    """Tag every sample with phase and state from the kinematics and the load level."""
    v = prob.v
    vs = float(np.percentile(np.abs(v), 95)) or 1.0
    slow = np.abs(v) < 0.05 * vs
    sign_change = np.zeros(prob.n, dtype=bool)
    window = max(int(0.05 / prob.dt), 2)
    flips = np.flatnonzero(np.diff(np.sign(v)) != 0)
    for f in flips:
        sign_change[max(f - window, 0): f + window] = True
    if prob.phase is not None:
        phase = prob.phase.astype(str)
    else:
        phase = np.where(sign_change, "reversal", np.where(slow, "hold", "sliding"))
    direction = np.where(slow, "v~0", np.where(v > 0, "v>0", "v<0"))
    q1, q2 = np.percentile(np.abs(load), [33, 67])
    level = np.where(np.abs(load) > q2, "high load",
                     np.where(np.abs(load) > q1, "mid load", "low load"))
    return np.char.add(np.char.add(np.char.add(phase, " ("), np.char.add(direction, ", ")),
                       np.char.add(level, ")"))


def segments(prob: Problem, residual: F64, load: F64, *, max_segments: int = 12,
             cover: float = 0.6) -> list[Segment]:
    """Return the segments holding most of the residual energy, largest share first."""
    tags = kinematic_tags(prob, load)
    energy = residual**2
    total = float(energy.sum()) or 1.0
    mean = total / prob.n
    segs: list[Segment] = []
    for f, sl in enumerate(prob.file_slices()):
        n = sl.stop - sl.start
        w = max(n // 200, 5)
        idx = np.arange(sl.start, sl.stop, w)
        win_tag = [_majority(tags[i: min(i + w, sl.stop)]) for i in idx]
        start = 0
        for k in range(1, len(idx) + 1):
            if k == len(idx) or win_tag[k] != win_tag[start]:
                a, b = int(idx[start]), int(min(idx[k] if k < len(idx) else sl.stop, sl.stop))
                e = float(energy[a:b].sum())
                segs.append(Segment(file=prob.files[f], t_start=float(prob.t[a]),
                                    t_end=float(prob.t[b - 1]), phase=win_tag[start],
                                    share=e / total, density=e / max(b - a, 1) / mean))
                start = k
    segs.sort(key=lambda s: -s.share)
    out: list[Segment] = []
    acc = 0.0
    for s in segs:
        if acc >= cover or len(out) >= max_segments:
            break
        out.append(s)
        acc += s.share
    return out


def _majority(tags: NDArray[np.str_]) -> str:
    values, counts = np.unique(tags, return_counts=True)
    return str(values[int(np.argmax(counts))])


def channel_rmse(prob: Problem, residual: F64) -> float:
    """Return the RMSE of a residual over every sample."""
    return float(np.sqrt(np.mean(residual**2)))
