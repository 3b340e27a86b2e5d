"""What an engine tick takes in and hands back: queued frames, their results, the counters.

A frame waits for its tick either as a ``_Work`` (the coroutine path, answered through a
future) or as a ``Raw`` tuple (the callback socket, answered through its ``FastOwner``);
``Result`` is one frame's estimates and ``EngineStats`` counts what the ticks did.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]
Strategy = Literal["batched", "unbatched", "naive"]
STRATEGIES: tuple[Strategy, ...] = ("batched", "unbatched", "naive")


@dataclass(frozen=True)
class Result:
    """Estimates of one frame: ADC, newton and the interval bounds (newton) if known."""

    adc: F32
    newton: F32
    interval: tuple[F32, F32] | None


class FrameRejected(Exception):
    """A raw frame failed the tick's vectorised check (a NaN or inf): never stepped."""


class FastOwner(Protocol):
    """Who queued a raw binary frame (the callback socket path): told once per frame."""

    def fast_answer(self, seq: int, message: memoryview) -> bool:
        """Write the frame's estimates message; return whether it was sent."""

    def fast_rejected(self, data: bytes) -> None:
        """The frame has a NaN or inf: hand it to the exact per-frame check."""

    def fast_failed(self, exc: BaseException) -> None:
        """The tick failed."""


# A raw frame waiting for its tick: slot, the message (header first), seq, owner, and
# perf_counter() when it was queued. A tuple, not an object: one is made per frame.
Raw = tuple[int, bytes, int, FastOwner, float]
Answered = Callable[[NDArray[np.float64]], None]  # server seconds of a tick's answered frames


@dataclass
class _RawOut:
    """A tick's answers to its raw frames.

    ``messages``: per group of frames stepped together, one buffer of their estimates
    messages and their (start, end) spans in it (``_tick.answer_rows``). ``where[i]`` =
    (group, row): raw frame i's message is ``buffer[spans[row, 0]:spans[row, 1]]`` of
    that group; group −1: no message, its error is ``errors[i]``.
    """

    messages: list[tuple[NDArray[np.uint8], NDArray[np.int64]]]
    where: NDArray[np.int64]
    errors: dict[int, BaseException]


@dataclass(slots=True)
class _Work:
    slot: int
    kind: Literal["step", "window"]
    x: F32  # step: (T, F); window: (W, T, F); a raw frame's rows once the tick decoded it
    future: asyncio.Future[Result] | None = field(repr=False)

    def finish(self, outcome: Result | BaseException) -> None:
        """Hand the frame's estimates (or the tick's error) to whoever waits."""
        if self.future is not None and not self.future.done():
            if isinstance(outcome, BaseException):
                self.future.set_exception(outcome)
            else:
                self.future.set_result(outcome)


@dataclass
class EngineStats:
    """Counters of one engine (read by the dashboard and the benchmark)."""

    ticks: int = 0
    calls: int = 0
    rows: int = 0
    compute_s: float = 0.0
    max_batch: int = 0
    # CPU time of the tick's thread: in ONNX Runtime's step calls (the model's own cost
    # inside the server), and in the whole of the stateful ticks' compute (decode, gather,
    # model, encode); the benchmark sets them against the server's CPU per sample.
    model_cpu_s: float = 0.0
    tick_cpu_s: float = 0.0
