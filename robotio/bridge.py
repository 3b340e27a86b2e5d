"""`tipforce robot stream`: a robot's RTDE data, resampled to 300 Hz, through the stream API.

A :class:`RobotSource` yields raw batches at the robot's own rate (500 Hz on e-Series);
:class:`OnlineResampler` turns them into the trial format's 300 Hz samples as they arrive;
the bridge sends them in frames over the existing WebSocket protocol (``client.stream``,
unchanged) and shows the estimates live. Two sources: :class:`RtdeSource` (a UR controller
or URSim through ``ur_rtde``) and :class:`LogSource` (an RTDE CSV log replayed in real time).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from physics.trial import FEATURES, LABEL, SAMPLE_RATE_HZ
from robotio.errors import RobotIOError, SourceUnavailableError

#: Anti-aliasing FIR length at 500 Hz: 21 taps delay the stream by 10 samples = 20 ms.
ONLINE_TAPS = 21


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


class OnlineResampler:
    """Causal resampling of a live stream onto a 300 Hz grid, batch by batch.

    The offline importer uses the zero-phase ``resample_poly``, which needs the whole
    recording; live, each sample is needed as soon as it arrives. So: a short linear-phase
    FIR low-pass (``scipy.signal.firwin``, cutoff 120 Hz, below the 150 Hz Nyquist of the
    output) with its state carried between batches (``lfilter`` with ``zi``), its constant
    group delay taken off the stamps, then linear interpolation onto ``t0 + k / 300``.
    At or below 300 Hz input (CB3 at 125 Hz) no filter is needed; only interpolation.
    """

    def __init__(self, in_rate_hz: float, width: int, out_rate_hz: float = SAMPLE_RATE_HZ,
                 taps: int = ONLINE_TAPS) -> None:
        from scipy.signal import firwin

        self.out_rate = out_rate_hz
        self.b: np.ndarray | None = None
        self.delay_s = 0.0
        if in_rate_hz > 1.01 * out_rate_hz:
            self.b = firwin(taps, 0.8 * out_rate_hz / 2, fs=in_rate_hz)
            self.delay_s = (taps - 1) / 2 / in_rate_hz
        self.width = width
        self.zi: np.ndarray | None = None
        self.t0: float | None = None
        self.prev: tuple[float, np.ndarray] | None = None
        self.next_k = 0

    def push(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add raw samples; return the new 300 Hz stamps and rows (possibly none)."""
        from scipy.signal import lfilter, lfilter_zi

        if len(t) == 0:
            return np.empty(0), np.empty((0, self.width))
        if self.b is not None:
            if self.zi is None:  # start in steady state on the first sample: no transient
                self.zi = lfilter_zi(self.b, np.ones(1))[:, None] * x[:1]
            y, self.zi = lfilter(self.b, np.ones(1), x, axis=0, zi=self.zi)
        else:
            y = x
        td = t - self.delay_s
        if self.prev is None:
            self.t0 = float(td[0])
            tt, yy = td, y
        else:
            tt = np.concatenate([[self.prev[0]], td])
            yy = np.vstack([self.prev[1][None], y])
        self.prev = (float(td[-1]), y[-1].copy())
        assert self.t0 is not None
        k_end = int(np.floor((tt[-1] - self.t0) * self.out_rate + 1e-9))
        ks = np.arange(self.next_k, k_end + 1)
        self.next_k = k_end + 1
        tg = self.t0 + ks / self.out_rate
        rows = np.column_stack([np.interp(tg, tt, yy[:, j]) for j in range(self.width)])
        return tg, rows.reshape(len(tg), self.width)


class LogSource:
    """An RTDE CSV log replayed at its own pace (``speed`` times real time)."""

    def __init__(self, path: Path, *, speed: float = 1.0, fsr_column: str | None = "fsr",
                 wrench: str = "actual_TCP_force", batch_s: float = 0.01) -> None:
        from robotio.rtde import read_rtde_log

        if speed <= 0:
            raise RobotIOError(f"--speed {speed}: must be positive")
        self.log = read_rtde_log(path, fsr_column=fsr_column, wrench=wrench)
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


@dataclass
class BridgeConfig:
    """Where and how to stream."""

    url: str
    model: str = "tipforce-lstm"
    version: str | None = None
    surface: str | None = None
    tool: str | None = None
    frame: int = 10  # 300 Hz samples per frame
    duration: float | None = None
    log: Path | None = None
    api_key: str | None = None
    live: bool = True
    binary: bool = True


@dataclass
class BridgeSummary:
    """What one bridge run sent and got back."""

    source: str
    source_rate_hz: float
    samples: int = 0
    frames: int = 0
    seconds: float = 0.0
    rtt_ms: list[float] = field(default_factory=list)
    rmse_adc: float | None = None
    log: Path | None = None
    context: dict[str, Any] = field(default_factory=dict)
    missed: int = 0  # live source: robot packages the loop did not read (interpolated over)

    def describe(self) -> str:
        rtt = f", round trip p50 {np.median(self.rtt_ms):.1f} ms" if self.rtt_ms else ""
        rmse = f", RMSE against the FSR {self.rmse_adc:.1f} ADC" if self.rmse_adc else ""
        logged = f"; logged to {self.log}" if self.log else ""
        if self.missed:
            logged += f"; {self.missed} robot packages missed (interpolated over)"
        return (f"{self.source} ({self.source_rate_hz:.0f} Hz) → {self.samples} samples at "
                f"300 Hz in {self.frames} frames over {self.seconds:.1f} s{rtt}{rmse}{logged}")


class _Recorder:
    def __init__(self, has_fsr: bool) -> None:
        self.t: list[np.ndarray] = []
        self.x: list[np.ndarray] = []
        self.fsr: list[np.ndarray] = []
        self.adc: list[np.ndarray] = []
        self.newton: list[np.ndarray] = []
        self.has_fsr = has_fsr

    def add(self, t: np.ndarray, rows: np.ndarray, adc: np.ndarray, newton: np.ndarray) -> None:
        self.t.append(t)
        self.x.append(rows[:, :24])
        if self.has_fsr:
            self.fsr.append(rows[:, 24])
        self.adc.append(np.asarray(adc))
        self.newton.append(np.asarray(newton))

    def rmse(self) -> float | None:
        if not self.has_fsr or not self.fsr:
            return None
        err = np.concatenate(self.adc) - np.concatenate(self.fsr)
        return float(np.sqrt(np.mean(err ** 2)))

    def write(self, path: Path, meta: dict[str, Any]) -> Path:
        import pandas as pd

        from physics.trial import Trial, write_trial

        t = np.concatenate(self.t) if self.t else np.empty(0)
        t = t - (t[0] if len(t) else 0.0)
        x = np.vstack(self.x) if self.x else np.empty((0, 24))
        cols: dict[str, Any] = {"t": np.arange(len(t)) / SAMPLE_RATE_HZ}
        cols.update({c: x[:, j] for j, c in enumerate(FEATURES)})
        if self.has_fsr:
            cols[LABEL] = np.clip(np.round(np.concatenate(self.fsr)), 0.0, None)
        written = write_trial(Trial(pd.DataFrame(cols), meta), path)
        est = pd.DataFrame({"t": cols["t"], "force_adc": np.concatenate(self.adc),
                            "force_n": np.concatenate(self.newton)})
        est.to_csv(path.with_name(f"{path.stem}.estimates.csv"), index=False,
                   float_format="%.6g", lineterminator="\n")
        return written


def _view(summary: BridgeSummary, last_adc: float, last_n: float,
          last_fsr: float | None) -> Any:
    from rich.table import Table

    table = Table(title=f"tipforce robot stream — {summary.source}", show_header=False)
    table.add_row("force", f"{last_n:7.3f} N   ({last_adc:7.1f} ADC)")
    if last_fsr is not None:
        table.add_row("FSR", f"{last_fsr:7.1f} ADC")
    table.add_row("context", str(summary.context.get("surface") or "baseline z₀") + " × "
                  + str(summary.context.get("tool") or "—"))
    table.add_row("sent", f"{summary.samples} samples, {summary.frames} frames, "
                  f"{summary.seconds:.1f} s")
    if summary.rtt_ms:
        table.add_row("round trip", f"p50 {np.median(summary.rtt_ms[-300:]):.1f} ms")
    return table


def run_bridge(source: RobotSource, cfg: BridgeConfig) -> BridgeSummary:
    """Stream the source to the server until it ends (or ``cfg.duration``); return a summary."""
    from contextlib import nullcontext

    from rich.live import Live

    from client.stream import open_stream

    width = 24 + (1 if source.has_fsr else 0)
    resampler = OnlineResampler(source.rate_hz, width)
    summary = BridgeSummary(source=source.name, source_rate_hz=source.rate_hz)
    recorder = _Recorder(source.has_fsr)
    pending_t: list[np.ndarray] = []
    pending: list[np.ndarray] = []
    started = time.monotonic()
    live = Live(refresh_per_second=4, transient=False) if cfg.live else nullcontext()
    try:
        with open_stream(cfg.url, cfg.model, version=cfg.version, surface=cfg.surface,
                         tool=cfg.tool, api_key=cfg.api_key, binary=cfg.binary) as s, live:
            summary.context = dict(s.info.get("context") or {})

            def send(t: np.ndarray, rows: np.ndarray) -> None:
                t0 = time.perf_counter()
                est = s.send(rows[:, :24].astype(np.float32))
                summary.rtt_ms.append(1e3 * (time.perf_counter() - t0))
                recorder.add(t, rows, est.adc, est.newton)
                summary.samples += len(rows)
                summary.frames += 1
                summary.seconds = time.monotonic() - started
                if isinstance(live, Live):
                    live.update(_view(summary, float(est.adc[-1]), float(est.newton[-1]),
                                      float(rows[-1, 24]) if source.has_fsr else None))

            for batch in source.batches():
                raw = batch.x if batch.fsr is None else np.column_stack([batch.x, batch.fsr])
                tg, rows = resampler.push(batch.t, raw)
                if len(tg):
                    pending_t.append(tg)
                    pending.append(rows)
                n = sum(len(p) for p in pending)
                while n >= cfg.frame:
                    all_t, all_rows = np.concatenate(pending_t), np.vstack(pending)
                    send(all_t[:cfg.frame], all_rows[:cfg.frame])
                    pending_t, pending = [all_t[cfg.frame:]], [all_rows[cfg.frame:]]
                    n -= cfg.frame
                if cfg.duration is not None and time.monotonic() - started >= cfg.duration:
                    break
            if pending and sum(len(p) for p in pending):
                send(np.concatenate(pending_t), np.vstack(pending))
    finally:
        source.close()
    summary.seconds = time.monotonic() - started
    summary.rmse_adc = recorder.rmse()
    summary.missed = int(getattr(source, "missed", 0))
    if cfg.log is not None and summary.samples:
        meta = {"surface": cfg.surface or "", "tool": cfg.tool or "", "kind": "streamed",
                "source": source.name, "source_rate_hz": source.rate_hz,
                "model": cfg.model, "context": summary.context,
                "notes": [f"resampled live: FIR {ONLINE_TAPS} taps, "
                          f"{resampler.delay_s * 1e3:.0f} ms delay taken off the stamps"]}
        summary.log = recorder.write(cfg.log, meta)
    return summary
