"""A preallocated pool of stream slots: recurrent state and per-row context inputs.

Every live stateful stream owns one row of each array. A tick gathers the rows of the
streams it steps (copied into contiguous batch arrays by ``take_rows``, compiled in
app/streaming/_tick.pyx: numpy's fancy indexing cost a few µs a call), runs one ONNX
Runtime call and scatters the new state back (``put_rows``). Nothing is allocated per stream at
run time, and freeing a slot only returns its index.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from app.streaming._tick import put_rows, take_rows
from runtime.onnx_runtime import ContextParams

F32 = NDArray[np.float32]
I64 = NDArray[np.int64]


class PoolFullError(Exception):
    """Every slot of the pool is in use."""


class StatePool:
    """Rows of h/c (one array per state input name) and γ, β, readout, interval per slot."""

    def __init__(self, capacity: int, *, state_names: Sequence[str], hidden: int, d_h: int,
                 d_readout: int) -> None:
        self.capacity = capacity
        self.state = {n: np.zeros((capacity, hidden), np.float32) for n in state_names}
        self.gamma = np.zeros((capacity, d_h), np.float32)
        self.beta = np.zeros((capacity, d_h), np.float32)
        self.readout_w = np.zeros((capacity, d_readout), np.float32)
        self.readout_b = np.zeros((capacity,), np.float32)
        self.half_width = np.full((capacity,), np.nan, np.float32)  # ADC; NaN: no interval
        # Lowest index first, so a small pool keeps its live rows close together.
        self._free = list(range(capacity - 1, -1, -1))

    @property
    def in_use(self) -> int:
        """Return how many slots are taken."""
        return self.capacity - len(self._free)

    def allocate(self) -> int:
        """Return a free slot with zero state."""
        if not self._free:
            raise PoolFullError(f"all {self.capacity} stream slots are in use")
        slot = self._free.pop()
        self.zero(slot)
        return slot

    def release(self, slot: int) -> None:
        """Return a slot to the pool."""
        self._free.append(slot)

    def zero(self, slot: int) -> None:
        """Zero a slot's recurrent state."""
        for arr in self.state.values():
            arr[slot] = 0.0

    def set_context(self, slot: int, ctx: ContextParams, half_width: float | None) -> None:
        """Write a context's graph inputs (and interval half-width, ADC) into a slot."""
        self.gamma[slot] = ctx.gamma
        self.beta[slot] = ctx.beta
        self.readout_w[slot] = ctx.readout_w
        self.readout_b[slot] = ctx.readout_b
        self.half_width[slot] = np.nan if half_width is None else half_width

    def context_rows(self, idx: I64) -> dict[str, F32]:
        """Gather the context inputs of the given slots."""
        idx = np.ascontiguousarray(idx, np.int64)
        return {"gamma": _take(self.gamma, idx), "beta": _take(self.beta, idx),
                "readout_w": _take(self.readout_w, idx),
                "readout_b": _take(self.readout_b[:, None], idx)[:, 0]}

    def gather_state(self, idx: I64) -> dict[str, F32]:
        """Gather the recurrent state of the given slots."""
        idx = np.ascontiguousarray(idx, np.int64)
        return {n: _take(arr, idx) for n, arr in self.state.items()}

    def scatter_state(self, idx: I64, new: dict[str, F32]) -> None:
        """Write the new recurrent state of the given slots back."""
        idx = np.ascontiguousarray(idx, np.int64)
        for n, arr in self.state.items():
            put_rows(arr, idx, np.ascontiguousarray(new[n], np.float32))


def _take(src: F32, idx: I64) -> F32:
    """``src[idx]`` for a (rows, width) float32 array."""
    out = np.empty((len(idx), src.shape[1]), np.float32)
    take_rows(src, idx, out)
    return out
