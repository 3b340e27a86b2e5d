"""Replay trials at robot rate as N robots through the stream client, with a live table."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.live import Live
from rich.table import Table

from client.stream import StreamClosed, StreamError, open_async_stream
from signals.trial import SCHEMA_META, Trial, read_trial

SHOWN_ROBOTS = 16  # rows of the live table; the summary row covers every robot


@dataclass(frozen=True)
class ReplayConfig:
    """What to replay, where, and how fast."""

    files: list[Path]
    url: str
    model: str
    version: str | None = None
    robots: int = 1
    surface: str | None = None
    tool: str | None = None
    context: dict[str, str] | None = None  # the context's labels (any signal schema)
    baseline: bool = False
    strict: bool = False  # a regime without a context is an error, not z₀
    rate: float = 300.0
    frame: int = 10
    loop: bool = False
    duration: float | None = None
    binary: bool = True
    api_key: str | None = None


@dataclass
class RobotStats:
    """Running figures of one robot."""

    name: str
    file: str
    context: str = "…"
    samples: int = 0
    frames: int = 0
    passes: int = 0  # times the whole trial was sent (--loop goes round)
    late: int = 0
    errors: int = 0
    last_est: float = float("nan")
    last_fsr: float = float("nan")
    sq_err: float = 0.0
    n_err: int = 0
    latency_ms: list[float] = field(default_factory=list)
    state: str = "connecting"
    unit: str = "N"  # of the served estimate (the label's unit outside the swab)
    label_name: str = "FSR"

    @property
    def rmse(self) -> float:
        """Return the running RMSE (in ``unit``) of the estimate against the label."""
        return float(np.sqrt(self.sq_err / self.n_err)) if self.n_err else float("nan")

    def percentile(self, q: float) -> float:
        """Return a latency percentile (ms) over the frames so far."""
        return float(np.percentile(self.latency_ms, q)) if self.latency_ms else float("nan")


def _context(cfg: ReplayConfig, trial: Trial
             ) -> tuple[str | None, str | None, dict[str, str] | None]:
    """Return the (surface, tool, labels) to open a robot's stream with."""
    if cfg.baseline:
        return None, None, None
    if cfg.context is not None:
        return cfg.surface, cfg.tool, cfg.context
    if SCHEMA_META in trial.meta and not (cfg.surface or cfg.tool):  # not a swab trial
        return None, None, trial.context or None
    return cfg.surface or trial.surface or None, cfg.tool or trial.tool or None, None


async def _robot(i: int, trial: Trial, path: Path, cfg: ReplayConfig, st: RobotStats,
                 stop_at: float | None) -> None:
    x = trial.features()
    fsr = trial.label() if trial.has_label else None
    surface, tool, labels = _context(cfg, trial)
    period = cfg.frame / cfg.rate
    try:
        async with open_async_stream(cfg.url, cfg.model, version=cfg.version, surface=surface,
                                     tool=tool, context=labels, binary=cfg.binary,
                                     api_key=cfg.api_key, label=st.name,
                                     strict=cfg.strict) as s:
            ctx = s.info.get("context")
            why = (s.info.get("parameters") or {}).get("baseline_reason", "requested")
            st.context = (f"{'×'.join(ctx['labels'].values())} r{ctx['revision']}" if ctx
                          else "z₀" if why == "requested" else f"z₀ ({why})")
            st.unit = str(s.info.get("estimate_unit", "N"))
            name = str((s.info.get("label") or {}).get("name", "fsr"))
            st.label_name = "FSR" if name == "fsr" else name
            coeffs = np.asarray(s.info.get("fsr_coeffs", [1 / 120, 0]), np.float64)
            st.state = "streaming"
            start = time.perf_counter() + (i % 10) * period / 10  # spread the robots
            k = lo = 0
            while not (stop_at and time.perf_counter() > stop_at):
                if lo + cfg.frame > len(x) and not (cfg.loop and lo < len(x)):
                    if not cfg.loop:
                        break
                    # The trial starts again: a new trial on the same robot, zero state.
                    lo = 0
                    await s.reset()
                # With --loop the last frame of a pass may be shorter (4,501 rows in
                # frames of 10): it is sent as it is, and the next pass starts at row 0.
                hi = min(lo + cfg.frame, len(x))
                due = start + k * period
                delay = due - time.perf_counter()
                if delay > 0:
                    await asyncio.sleep(delay)
                chunk = slice(lo, hi)
                f = None if fsr is None else fsr[chunk]
                sent = time.perf_counter()
                try:
                    est = await s.send(x[chunk], fsr=f)
                except StreamError:
                    st.errors += 1
                    k, lo = k + 1, hi
                    continue
                now = time.perf_counter()
                st.latency_ms.append(1e3 * (now - sent))
                st.late += now - due > period
                st.frames += 1
                st.samples += hi - lo
                st.passes += hi == len(x)
                st.last_est = float(est.newton[-1])
                if f is not None:
                    fsr_n = np.polyval(coeffs, f.astype(np.float64))
                    st.last_fsr = float(fsr_n[-1])
                    st.sq_err += float(np.sum((est.newton - fsr_n) ** 2))
                    st.n_err += len(f)
                k, lo = k + 1, hi
            st.state = "done"
    except StreamClosed as exc:
        st.state = f"closed {exc.code}: {exc.reason}"
    except StreamError as exc:
        st.state = f"error {exc.code}: {exc.message}"


def _table(stats: list[RobotStats], elapsed: float) -> Table:
    """Return the live table: 9 columns, so that it fits an 80-column terminal."""
    unit, what = (stats[0].unit, stats[0].label_name) if stats else ("N", "FSR")
    t = Table(title=f"tipforce stream replay · {len(stats)} robot(s) · {elapsed:.1f} s",
              caption=f"estimate and {what} in {unit}; RMSE of the estimate against the "
                      f"{what}; p99: round trip, ms; late/err: frames after their slot / "
                      "refused")
    for col in ("robot", "context", "samples", "est.", what, "RMSE", "p99", "late/err",
                "state"):
        t.add_column(col, overflow="fold",
                     justify="left" if col in ("robot", "context", "state") else "right")
    for st in stats[:SHOWN_ROBOTS]:
        state = st.state if st.state != "streaming" or not st.passes else f"pass {st.passes + 1}"
        t.add_row(st.name, st.context, f"{st.samples:,}",
                  f"{st.last_est:.2f}", f"{st.last_fsr:.2f}", f"{st.rmse:.2f}",
                  f"{st.percentile(99):.1f}", f"{st.late}/{st.errors}", state)
    if len(stats) > SHOWN_ROBOTS:
        lat = [v for st in stats for v in st.latency_ms]
        t.add_row(f"all {len(stats)}", "", f"{sum(s.samples for s in stats):,}", "", "", "",
                  f"{np.percentile(lat, 99):.1f}" if lat else "",
                  f"{sum(s.late for s in stats)}/{sum(s.errors for s in stats)}", "")
    return t


async def run_replay(cfg: ReplayConfig, console: Console) -> list[RobotStats]:
    """Replay the trials as cfg.robots robots until the trials end (or the duration)."""
    trials = [read_trial(p) for p in cfg.files]
    stats = [RobotStats(name=f"robot-{i + 1}", file=cfg.files[i % len(trials)].name)
             for i in range(cfg.robots)]
    t0 = time.perf_counter()
    stop_at = t0 + cfg.duration if cfg.duration else None
    tasks = [asyncio.create_task(_robot(i, trials[i % len(trials)], cfg.files[i % len(trials)],
                                        cfg, stats[i], stop_at)) for i in range(cfg.robots)]
    with Live(_table(stats, 0.0), console=console, refresh_per_second=4) as live:
        while not all(t.done() for t in tasks):
            await asyncio.sleep(0.25)
            live.update(_table(stats, time.perf_counter() - t0))
        live.update(_table(stats, time.perf_counter() - t0))
    for t in tasks:
        t.result()  # surface an unexpected exception of a robot
    return stats
