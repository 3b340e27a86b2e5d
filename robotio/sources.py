"""Where a live bridge's robot samples come from: raw batches at the robot's own rate.

A :class:`RobotSource` yields :class:`RawBatch` es (stamps, the 24 features, the FSR if
logged). Two sources: :class:`RtdeSource` (a UR controller or URSim through ``ur_rtde``)
and :class:`LogSource` (an RTDE CSV log replayed in real time).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from robotio.errors import RobotIOError, SourceUnavailableError


@dataclass(frozen=True)
class RawBatch:
    """Consecutive robot samples: stamps (s, robot clock), the 24 features, the FSR if any."""

    t: np.ndarray  # (n,)
    x: np.ndarray  # (n, 24)
    fsr: np.ndarray | None = None  # (n,)


class RobotSource(Protocol):
    """Where robot samples come from, at the robot's rate."""

    name: str
    rate_hz: float
    has_fsr: bool

    def batches(self) -> Iterator[RawBatch]:
        """Yield batches as the robot produces them (blocking between them)."""
        ...

    def close(self) -> None:
        """Release the connection or file."""
        ...


class LogSource:
    """An RTDE CSV log replayed at its own pace (``speed`` times real time)."""

    def __init__(self, path: Path, *, speed: float = 1.0, fsr_column: str | None = "fsr",
                 wrench: str = "actual_TCP_force", batch_s: float = 0.01,
                 fsr_scale: float = 1.0) -> None:
        from robotio.rtde import read_rtde_log

        if speed <= 0:
            raise RobotIOError(f"--speed {speed}: must be positive")
        # fsr_scale: ADC counts per unit of the FSR column (a volts input, say), as import.
        self.log = read_rtde_log(path, fsr_column=fsr_column, wrench=wrench,
                                 fsr_scale=fsr_scale)
        self.name = f"log {path.name}"
        steps = np.diff(self.log.t)
        self.rate_hz = float(1.0 / np.median(steps)) if len(steps) else 500.0
        self.has_fsr = self.log.fsr is not None
        self.speed, self.batch_s = speed, batch_s

    def batches(self) -> Iterator[RawBatch]:
        t, x, fsr = self.log.t, self.log.features, self.log.fsr
        start_wall, i = time.monotonic(), 0
        while i < len(t):
            j = int(np.searchsorted(t, t[i] + self.batch_s, side="right"))
            due = start_wall + (t[j - 1] - t[0]) / self.speed  # when the last sample exists
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            yield RawBatch(t[i:j], x[i:j], None if fsr is None else fsr[i:j])
            i = j

    def close(self) -> None:
        pass


class RtdeSource:
    """A UR controller (or URSim) read live with ur_rtde's RTDEReceiveInterface."""

    def __init__(self, robot_ip: str, *, frequency: float = 500.0,
                 wrench: str = "ft_raw_wrench", batch: int = 5) -> None:
        try:
            import rtde_receive
        except ImportError as exc:
            raise SourceUnavailableError(
                "the live RTDE source needs ur_rtde: pip install 'tipforce[robot]' (or "
                "`pip install ur-rtde`); without it, replay a log with --replay") from exc
        if wrench not in ("ft_raw_wrench", "actual_TCP_force"):
            raise RobotIOError(f"--wrench {wrench!r}: expected ft_raw_wrench or actual_TCP_force")
        try:
            self.rtde = rtde_receive.RTDEReceiveInterface(robot_ip, frequency)
        except RuntimeError as exc:
            raise SourceUnavailableError(f"cannot connect to RTDE at {robot_ip} ({exc})",
                                         source="rtde") from exc
        self.name = f"rtde {robot_ip}"
        self.rate_hz, self.has_fsr, self.batch = frequency, False, batch
        self.missed = 0  # packages the loop did not see (a step > 1.5 periods)
        self._wrench = (self.rtde.getFtRawWrench if wrench == "ft_raw_wrench"
                        else self.rtde.getActualTCPForce)

    def _read(self) -> tuple[float, list[float]]:
        r = self.rtde
        return float(r.getTimestamp()), [*r.getActualQ(), *r.getActualQd(),
                                         *r.getTargetMoment(), *self._wrench()]

    def batches(self) -> Iterator[RawBatch]:
        last = -np.inf
        ts: list[float] = []
        rows: list[list[float]] = []
        while self.rtde.isConnected():
            start = self.rtde.initPeriod()
            stamp, row = self._read()
            if stamp > last:  # the receive thread has a new package
                if np.isfinite(last) and stamp - last > 1.5 / self.rate_hz:
                    self.missed += round((stamp - last) * self.rate_hz) - 1
                last = stamp
                ts.append(stamp)
                rows.append(row)
            if len(ts) >= self.batch:
                yield RawBatch(np.asarray(ts), np.asarray(rows))
                ts, rows = [], []
            self.rtde.waitPeriod(start)
        raise SourceUnavailableError("the RTDE connection closed", source=self.name)

    def close(self) -> None:
        self.rtde.disconnect()
