"""`tipforce robot stream`: a robot's RTDE data, resampled to 300 Hz, through the stream API.

A :class:`RobotSource` yields raw batches at the robot's own rate (500 Hz on e-Series);
:class:`OnlineResampler` turns them into the trial format's 300 Hz samples as they arrive;
the bridge sends them in frames over the existing WebSocket protocol (``client.stream``,
unchanged) and shows the estimates live. Two sources: :class:`RtdeSource` (a UR controller
or URSim through ``ur_rtde``) and :class:`LogSource` (an RTDE CSV log replayed in real time).
The sources live in ``robotio.sources``, the resampler in ``robotio.online_resample``; this
module runs the bridge and records what it sent.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from physics.trial import FEATURES, LABEL, SAMPLE_RATE_HZ
from robotio.online_resample import ONLINE_TAPS, OnlineResampler
from robotio.sources import LogSource, RawBatch, RobotSource, RtdeSource

__all__ = ["ONLINE_TAPS", "BridgeConfig", "BridgeSummary", "LogSource", "OnlineResampler",
           "RawBatch", "RobotSource", "RtdeSource", "run_bridge"]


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
