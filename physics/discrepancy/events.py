"""Load events and what they say about memory: where a decay starts and how its size scales.

A fading memory of the load (relaxation, creep) starts at a load change and its size
follows the size of that change; a drift is a function of time alone. Two facts in the
data separate them, and both are checked here on the current residual:

* **onset** — a decay anchored at the end of each load change (columns
  Δxₑ·e^(−(t−tₑ)/τ) after event e) against one anchored at the start of the record
  (e^(−t/τ)), on a log grid of τ, least squares on the training blocks. When the only
  load change sits at the record's start the two are the same columns: one step cannot
  tell them apart, and the answer says so.
* **scaling** — with load changes of different sizes, the decay with one amplitude per
  event against amplitudes proportional to the steps: relaxation's size follows the step.

Load changes are significant moves: runs of |ẋ| above 5 % of its 99.5th percentile whose
travel is at least 2 % of the stroke, so a noisy strain signal makes no events of its own.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter
from scipy.signal import lfilter

from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

MIN_TRAVEL = 0.02  # share of the stroke a move must cover to count as a load change
#: One anchoring wins when it leaves at most half the other's squared error and the
#: difference is at least this share of the residual: below that both fit to the noise.
CLEAR = 0.05


@dataclass(frozen=True)
class Event:
    """One load change: its file, the samples it spans and the step in the motion."""

    file: int
    start: int
    stop: int  # first sample after the move
    step: float


def events(prob: Problem) -> list[Event]:
    """Return the significant load changes of every file, in order."""
    speed = np.abs(prob.v)
    fast = speed > 0.05 * (float(np.percentile(speed, 99.5)) or 1.0)
    # Of the whole stroke: a percentile range would shrink to the noise for a record that
    # holds one level 98 % of the time (a single ramp and hold).
    stroke = float(np.ptp(prob.x))
    out: list[Event] = []
    if stroke <= 1e-9 * (float(np.max(np.abs(prob.x))) or 1.0):
        return out  # the motion never moves (round-off is no load change)
    travel = MIN_TRAVEL * stroke
    for f, sl in enumerate(prob.file_slices()):
        mv = fast[sl].astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], mv, [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            x = prob.x[sl.start + a:sl.start + b]
            if float(np.ptp(x)) >= travel:
                out.append(Event(f, sl.start + int(a), sl.start + int(b),
                                 float(prob.x[sl.start + b - 1] - prob.x[sl.start + a])))
    return out


def reversals(prob: Problem) -> int:
    """Return how often the motion reverses between load changes (steps of opposite sign)."""
    evs = events(prob)
    return sum(1 for a, b in itertools.pairwise(evs)
               if a.file == b.file and a.step * b.step < 0)


def moving_share(prob: Problem) -> float:
    """Return the share of samples taken while a load change is under way."""
    return float(np.mean(moving(prob))) if prob.n else 0.0


def motion_noise(prob: Problem) -> float:
    """Return the noise of the (smoothed) motion: robust spread about a running median."""
    out = []
    for sl in prob.file_slices():
        x = prob.x[sl]
        if len(x) < 21:
            continue
        dev = x - median_filter(x, size=21, mode="nearest")
        out.append(float(np.median(np.abs(dev))) / 0.6745)
    return max(out) if out else 0.0


def starts_loaded(prob: Problem, sl: slice) -> bool:
    """Return whether a file starts held under a load applied before it (a memory may run).

    Held: no load change in its first 5 %; loaded: the motion starts at ≥ half its largest
    magnitude in the file (strain, like any deformation, counted from the unloaded state).
    """
    t, x = prob.t[sl], prob.x[sl]
    early = sl.start + int(np.searchsorted(t, 0.05 * float(t[-1])))
    if any(e.start < early for e in events(prob) if sl.start <= e.start < sl.stop):
        return False
    peak = float(np.max(np.abs(x)))
    return peak > 0 and abs(float(x[0])) >= 0.5 * peak


def moving(prob: Problem) -> NDArray[np.bool_]:
    """Return where a significant load change is under way."""
    out = np.zeros(prob.n, dtype=bool)
    for e in events(prob):
        out[e.start:e.stop] = True
    return out


def per_file(prob: Problem) -> float:
    """Return the mean number of load changes per file."""
    return len(events(prob)) / max(len(prob.file_slices()), 1)


def since_last(prob: Problem) -> F64:
    """Return, per sample, the time since the last load change ended (inf before the first)."""
    out = np.full(prob.n, np.inf)
    slices = prob.file_slices()
    for e in events(prob):
        end = slices[e.file].stop
        out[e.start:e.stop] = 0.0
        out[e.stop:end] = prob.t[e.stop:end] - prob.t[e.stop - 1]
    return out


@dataclass(frozen=True)
class Anchor:
    """What the residual says about where a decay starts and whether it follows the load."""

    verdict: str  # "event", "time" or "undecided"
    event_share: float  # squared error left by the event-anchored decay (share of the residual)
    start_share: float  # ... and by the decay anchored at the record's start
    n_events: int
    scales: bool | None  # its size follows the step (None: one step size only)
    sentence: str


def _decays(u: F64, keep: float) -> F64:
    """Return impulses u, each decaying by `keep` per sample (a first-order filter)."""
    return np.asarray(lfilter([1.0], [1.0, -keep], u), dtype=np.float64)


def _sse(cols: list[F64], r: F64, rows: NDArray[np.bool_]) -> float:
    A = np.column_stack([np.ones(int(rows.sum())), *[c[rows] for c in cols]])
    coef, *_ = np.linalg.lstsq(A, r[rows], rcond=None)
    res = r[rows] - A @ coef
    return float(res @ res)


#: The scaling test needs few load changes: with many, one free amplitude per change is
#: a large model that fits noise, and the comparison says nothing.
MAX_SCALING_EVENTS = 8


def anchor(prob: Problem, r: F64, load: F64 | None = None) -> Anchor:
    """Return where a decay in the residual r starts, and whether its size follows the steps.

    ``load`` (default: the motion) is what the step sizes are read on: for the swab
    replay, the predicted force, since the sensor's load is not proportional to the
    penetration.
    """
    slices = prob.file_slices()
    # A file that starts held under load carries the memory of a load change before it:
    # count its first sample as one (step: the load it starts at).
    loaded = [Event(f, sl.start, sl.start + 1, float(prob.x[sl.start]))
              for f, sl in enumerate(slices) if starts_loaded(prob, sl)]
    evs = sorted(loaded + events(prob), key=lambda e: e.start)
    if load is not None:
        evs = [Event(e.file, e.start, e.stop, float(load[e.stop - 1] - load[e.start]))
               for e in evs]
    T = max(float(prob.t[s][-1]) for s in slices)
    taus = np.geomspace(max(20 * prob.dt, 1e-3 * T), T, 6)
    rows = ~prob.holdout_mask & ~moving(prob)
    total = float(np.sum((r[rows] - r[rows].mean()) ** 2)) or 1.0
    # Σₑ Δxₑ·e^(−(t−tₑ)/τ) after each event is a first-order filter driven by an impulse of
    # Δxₑ at the end of event e, run per file (uniform sampling).
    impulses = np.zeros(prob.n)
    for e in evs:
        impulses[e.stop - 1] += e.step
    prop = [prob.per_file(partial(_decays, keep=float(np.exp(-prob.dt / tau))), impulses)
            for tau in taus]
    few = 2 <= len(evs) <= MAX_SCALING_EVENTS
    free: list[F64] = []
    for e in evs if few else []:
        end = slices[e.file].stop
        for tau in taus:
            dec = np.zeros(prob.n)
            dec[e.stop:end] = np.exp(-(prob.t[e.stop:end] - prob.t[e.stop - 1]) / tau)
            free.append(dec)
    start = [np.exp(-prob.t / tau) for tau in taus]
    s_event = _sse(prop, r, rows) / total if evs else 1.0
    s_start = _sse(start, r, rows) / total
    sizes = np.abs([e.step for e in evs])
    scales: bool | None = None
    if few and float(sizes.max()) >= 1.5 * float(sizes.min()):
        s_free = _sse(free, r, rows) / total
        scales = bool(s_event <= s_free + 0.1 * (1.0 - s_free))
    if evs and s_event <= 0.5 * s_start and s_start - s_event >= CLEAR and scales is not False:
        verdict = "event"
    elif (s_start <= 0.5 * s_event and s_event - s_start >= CLEAR) or scales is False:
        verdict = "time"
    else:
        verdict = "undecided"
    first = prob.t[evs[0].stop - 1] if evs else 0.0
    head = (f"{len(evs)} load change{'s' if len(evs) != 1 else ''} (the first ending at "
            f"t = {first:.3g} s): a decay anchored at the load changes leaves "
            f"{100 * s_event:.0f} % of the residual, one anchored at the record's start "
            f"{100 * s_start:.0f} %")
    if scales is True:
        head += "; its size follows the load step"
    elif scales is False:
        head += "; its size does not follow the load step"
    at_start = not evs or first <= 0.05 * T
    tail = {"event": "the decay starts at the load change, which a drift cannot know",
            "time": "the change starts with the record, not with the load",
            "undecided": ("the only load change is at the record's start, so one step cannot "
                          "tell a relaxation from a drift" if at_start and len(evs) <= 1 else
                          "neither anchoring fits clearly better")}[verdict]
    return Anchor(verdict, s_event, s_start, len(evs), scales, f"{head}: {tail}")
