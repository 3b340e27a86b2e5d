"""The diagnosis problem: recordings stacked into one sample axis, split into time blocks.

Every recording keeps its own time origin, and memory operators are applied file by file
(``Problem.per_file``) so no state leaks from one recording into the next. Held-out data
are whole time blocks spread evenly through each file; the remaining blocks are cross-
validation folds for model selection, so the reported fit is never scored on samples it saw.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from physics.discrepancy.signals import F64
from signals.errors import TipforceError

I64 = NDArray[np.int64]


class DiagnosisError(TipforceError, ValueError):
    """The recordings or options cannot be diagnosed; the message says what to change."""


@dataclass
class Recording:
    """One recording: its measured channel, its motion signal and any further columns."""

    name: str
    t: F64
    y: F64
    x: F64 | None = None
    columns: dict[str, F64] = field(default_factory=dict)
    phase: NDArray[np.str_] | None = None  # per-sample motion phase when known (swab)


@dataclass
class Terms:
    """Named regressor columns of a nominal model."""

    names: list[str]
    matrix: F64  # (N, p)
    values: dict[str, float] = field(default_factory=dict)  # nominal values, refit terms only

    @classmethod
    def empty(cls, n: int) -> Terms:
        return cls(names=[], matrix=np.zeros((n, 0)))


@dataclass
class Problem:
    """Stacked recordings with the nominal model's columns, kinematics and time blocks."""

    files: list[str]
    file_id: I64  # (N,)
    t: F64  # (N,) time since the start of each file, s
    dt: float
    y: F64  # (N,) measured channel
    base: F64  # (N,) fixed part of the nominal prediction
    free: Terms  # always fitted (lumped terms without a value)
    refit: Terms  # nominal parameters held at their value unless refitted
    x: F64  # (N,) smoothed motion
    v: F64
    a: F64
    normal: F64 | None
    phase: NDArray[np.str_] | None
    block: I64  # (N,) block index
    holdout_blocks: I64
    train_blocks: I64
    fold: I64  # fold of each training block (aligned with train_blocks)
    measured: str = "y"
    motion: str = "x"
    nominal_kind: str = "lumped"
    spec: str = ""  # the --nominal string (lumped:...), so a report can be applied again
    nominal_parameters: dict[str, float] = field(default_factory=dict)
    extras: dict[str, F64] = field(default_factory=dict)
    orient: float = 1.0  # +1 when the measured signal is the force that drives the motion
    window: int = 0  # Savitzky–Golay window of the derivatives, samples (the widest file's)
    windows: list[int] = field(default_factory=list)  # ... of each recording
    alt: Problem | None = None  # the same data with derivatives for a lagged sensor
    #: With a prefilter: the same recordings unfiltered (smoothed derivatives), where a
    #: model fitted in the prefiltered equation is run from the input alone (free run).
    raw: Problem | None = None
    #: How ẋ, ẍ were estimated and why (savgol or prefilter, the cross-validated scores).
    derivatives: dict[str, object] = field(default_factory=dict)
    #: With a state-variable prefilter, every column an effect adds goes through it (per
    #: file, times the edge weight) exactly as the target and the nominal columns did;
    #: one filter per recording, None for a recording that kept smoothed derivatives.
    colfilters: list[Callable[[F64], F64] | None] | None = None
    weight: F64 | None = None  # (N,) row weight; 0 where the prefilter's edges ring

    def prepare(self, cols: F64) -> F64:
        """Return effect columns as this problem's target sees them (prefiltered if any)."""
        if self.colfilters is None or cols.size == 0:
            return cols
        out = np.concatenate([fn(cols[s]) if fn is not None else cols[s]
                              for fn, s in zip(self.colfilters, self.file_slices(),
                                               strict=True)], axis=0)
        return out * (self.weight[:, None] if out.ndim == 2 else self.weight) \
            if self.weight is not None else out

    @property
    def n(self) -> int:
        return len(self.y)

    @property
    def holdout_mask(self) -> NDArray[np.bool_]:
        return np.isin(self.block, self.holdout_blocks)

    def pin_event_blocks(self, motion: F64, share: float = 0.2) -> list[int]:
        """Keep blocks that hold a large share of a file's motion in every fit, never scored.

        A relaxation test has one ramp: left out, the hold that remains has constant strain,
        where stiffness, offset and every modulus are one column, so the score of the ramp
        block measures the extrapolation, not the model. Such blocks (≥ `share` of the
        file's total variation of the motion) are always fitted; the scored blocks are the
        response after the events. Returns the pinned blocks.
        """
        pinned: list[int] = []
        for sl in self.file_slices():
            blocks = np.unique(self.block[sl])
            # Travel of the path through the means of each tenth of a block: noise on the
            # motion averages out there, so a noisy hold does not outweigh the ramp.
            tv = {int(b): _coarse_travel(motion[sl][self.block[sl] == b]) for b in blocks}
            total = sum(tv.values()) or 1.0
            # Only a record with one or two load changes (a ramp may straddle two blocks,
            # and a second step is a relaxation test too): with more, the others pin down
            # the stiffness when one is left out, and pinning would hide what the steps
            # show (a lag acts during the steps).
            if sum(v >= 0.05 * total for v in tv.values()) > MAX_PINNED_MOVES:
                continue
            pinned += [b for b, v in tv.items() if v >= share * total]
        if not pinned:
            return pinned
        keep = ~np.isin(self.holdout_blocks, pinned)
        if not np.any(keep):
            return []
        moved = self.holdout_blocks[~keep]
        self.holdout_blocks = self.holdout_blocks[keep]
        order = np.argsort(np.concatenate([self.train_blocks, moved]))
        train = np.concatenate([self.train_blocks, moved])[order]
        fold = np.concatenate([self.fold, np.full(len(moved), -1)])[order]
        fold[np.isin(train, pinned)] = -1
        self.train_blocks, self.fold = train.astype(np.int64), fold.astype(np.int64)
        return pinned

    def per_file(self, fn: Callable[[F64], F64], signal: F64) -> F64:
        """Apply an operator to each file's part of a stacked signal and restack the results."""
        slices = self.file_slices()
        if len(slices) == 1:
            return np.asarray(fn(signal))
        return np.concatenate([np.asarray(fn(signal[s])) for s in slices], axis=0)

    def file_slices(self) -> list[slice]:
        """Return the slice of each file in the stacked axis."""
        edges = np.flatnonzero(np.diff(self.file_id)) + 1
        starts = np.concatenate([[0], edges])
        stops = np.concatenate([edges, [self.n]])
        return [slice(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


#: Blocks with a move (≥ 5 % of the file's travel) up to which a file counts as a ramp test.
MAX_PINNED_MOVES = 4


def _coarse_travel(x: F64, parts: int = 10) -> float:
    """Return the total variation of the means of `parts` equal pieces of x (and its ends)."""
    if len(x) < 2 * parts:
        return float(np.sum(np.abs(np.diff(x))))
    means = np.array([float(np.mean(c)) for c in np.array_split(x, parts)])
    path = np.concatenate([[x[0]], means, [x[-1]]])
    return float(np.sum(np.abs(np.diff(path))))


def make_blocks(lengths: list[int], holdout: float, *, blocks_per_file: int = 40,
                folds: int = 5, min_block: int = 100) -> tuple[I64, I64, I64, I64]:
    """Split files into contiguous blocks; spread held-out blocks evenly; fold the rest."""
    if not 0.0 < holdout < 0.9:
        raise DiagnosisError(f"--holdout {holdout}: expected a fraction in (0, 0.9), e.g. 0.25")
    block = []
    hold: list[int] = []
    offset = 0
    for n in lengths:
        nb = int(np.clip(n // min_block, 4, blocks_per_file))
        ids = np.minimum((np.arange(n) * nb) // n, nb - 1)
        block.append(ids + offset)
        k = max(1, round(nb * holdout))
        picks = np.unique(np.floor((np.arange(k) + 0.5) * nb / k).astype(int))
        hold.extend(int(p) + offset for p in picks)
        offset += nb
    all_blocks = np.arange(offset)
    holdout_blocks = np.asarray(sorted(hold), dtype=np.int64)
    train_blocks = np.setdiff1d(all_blocks, holdout_blocks).astype(np.int64)
    fold = (np.arange(len(train_blocks)) % folds).astype(np.int64)
    return np.concatenate(block).astype(np.int64), holdout_blocks, train_blocks, fold
