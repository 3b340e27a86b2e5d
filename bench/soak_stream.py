"""Soak of the streaming benchmark: N robots at 300 Hz for minutes, memory over time.

Reuses bench/stream_server.py and bench/stream_load.py (server, registry, load generator):
one server (batched engine) stays up for the whole soak; the load runs in consecutive
windows (each window's robots open fresh streams, so slots are allocated and freed
again and again) while a thread samples the server's RSS and CPU every second. Prints
one row per window (frames, dropped, late, errors, p50/p99) and RSS at start and end;
plots RSS and p99 over time. Inputs are synthetic; the backbone is a randomly
initialised FiLM LSTM of the production shape (cost does not depend on the weights).

    python bench/soak_stream.py                 # 10 minutes, 300 robots
    python bench/soak_stream.py --minutes 3     # shorter
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT))

import stream_load as sl  # noqa: E402 - the streaming benchmark's load generator
import stream_server as srv  # noqa: E402 - and its server

from app.background import free_port  # noqa: E402

OUT = ROOT / "docs" / "results" / "reliability"


def rss_mb(pid: int) -> float:
    """Return a process's resident set size in MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class Sampler(threading.Thread):
    """Sample a process's RSS and CPU share every ``period`` seconds."""

    def __init__(self, pid: int, period: float = 1.0) -> None:
        super().__init__(daemon=True)
        self.pid, self.period = pid, period
        self.t0 = time.perf_counter()
        self.samples: list[tuple[float, float, float]] = []  # (s, RSS MiB, CPU share)
        self._halt = threading.Event()

    def run(self) -> None:
        """Sample until stopped."""
        last_t, last_c = time.perf_counter(), sl.cpu_seconds(self.pid)
        while not self._halt.wait(self.period):
            now, cpu = time.perf_counter(), sl.cpu_seconds(self.pid)
            self.samples.append((now - self.t0, rss_mb(self.pid),
                                 (cpu - last_c) / max(now - last_t, 1e-9)))
            last_t, last_c = now, cpu

    def stop(self) -> None:
        """Stop sampling."""
        self._halt.set()
        self.join(5)


def plot(samples: list[tuple[float, float, float]], windows: list[dict[str, Any]],
         path: Path, title: str) -> None:
    """RSS and server CPU over time, p99 per window."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [s[0] / 60 for s in samples]
    fig, (a, b) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True)
    a.plot(t, [s[1] for s in samples], color="tab:blue")
    a.set_ylabel("server RSS (MiB)")
    lo = min(s[1] for s in samples)
    a.set_ylim(lo * 0.9, max(s[1] for s in samples) * 1.1)
    a2 = a.twinx()
    a2.plot(t, [100 * s[2] for s in samples], color="tab:gray", alpha=0.4, lw=0.8)
    a2.set_ylabel("server CPU (% of a core)", color="tab:gray")
    a.set_title(title, fontsize=9)
    # One step per window, from the previous window's end to its own.
    ends = [0.0] + [w["end_s"] / 60 for w in windows]
    for key, name in (("p99_ms", "p99"), ("p50_ms", "p50")):
        values = [w[key] for w in windows]
        b.step(ends, [values[0], *values], where="pre", label=name)
    b.axhline(20, color="tab:red", ls="--", lw=0.8, label="target p99 20 ms")
    b.set_ylabel("frame latency (ms)")
    b.set_xlabel("minutes")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main() -> None:
    """Run the soak and print the per-window table and the RSS verdict."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--robots", type=int, default=300)
    ap.add_argument("--rate", type=float, default=300.0)
    ap.add_argument("--frame", type=int, default=10)
    ap.add_argument("--window-s", type=float, default=30.0, help="length of one load window")
    ap.add_argument("--generators", type=int, default=1)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--name", default="soak", help="prefix of the figure and JSON files")
    ap.add_argument("--pin", action="store_true",
                    help="server on CPU 0, load generators on the other CPUs")
    args = ap.parse_args()

    from rich.console import Console
    from rich.table import Table

    console = Console(width=140)
    console.print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    n_windows = max(1, round(args.minutes * 60 / args.window_s))
    windows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        srv.setup_registry(data, srv.export_backbone(Path(tmp) / "backbone", 64))
        port = free_port()
        server = srv.start_server(data, port, "batched")
        gen_cpus = None
        if args.pin:
            os.sched_setaffinity(server.pid, {0})
            gen_cpus = set(range(1, os.cpu_count() or 2))
        sampler = Sampler(server.pid)
        rss_start = rss_mb(server.pid)
        sampler.start()
        try:
            for k in range(n_windows):
                res = sl.run_load(port, args.robots, args.window_s, args.rate, args.frame,
                                  args.generators, gen_cpus)
                res["end_s"] = time.perf_counter() - sampler.t0
                res["rss_mb"] = rss_mb(server.pid)
                windows.append(res)
                console.print(f"window {k + 1}/{n_windows}: {res['answered']}/{res['expected']}"
                              f" frames, dropped {res['dropped']}, late {res['late']}, errors "
                              f"{res['errors']}, p99 {res['p99_ms']:.1f} ms, RSS "
                              f"{res['rss_mb']:.1f} MiB")
        finally:
            rss_end = rss_mb(server.pid)
            sampler.stop()
            server.terminate()
            server.wait(timeout=30)
    table = Table(title=f"soak: {args.robots} robots × {args.rate:g} Hz × {args.frame} "
                        f"samples/frame, {n_windows} windows of {args.window_s:g} s")
    for col in ("window", "end min", "frames", "dropped", "late", "errors", "open failed",
                "p50 ms", "p99 ms", "max ms", "RSS MiB"):
        table.add_column(col, justify="right")
    for i, w in enumerate(windows):
        table.add_row(str(i + 1), f"{w['end_s'] / 60:.1f}", f"{w['answered']}/{w['expected']}",
                      str(w["dropped"]), str(w["late"]), str(w["errors"]),
                      str(w["open_failed"]), f"{w['p50_ms']:.2f}", f"{w['p99_ms']:.2f}",
                      f"{w['max_ms']:.1f}", f"{w['rss_mb']:.1f}")
    console.print(table)
    # Flat memory: RSS after the first window (allocations warmed up) against the end.
    warm, last = windows[0]["rss_mb"], windows[-1]["rss_mb"]
    totals = {k: sum(w[k] for w in windows) for k in ("answered", "expected", "dropped",
                                                       "late", "errors", "open_failed")}
    console.print(f"RSS start {rss_start:.1f} MiB, after window 1 {warm:.1f} MiB, end "
                  f"{rss_end:.1f} MiB (growth after warm-up {last - warm:+.1f} MiB, "
                  f"{100 * (last - warm) / warm:+.1f}%)")
    console.print(f"totals: {totals}")
    args.out.mkdir(parents=True, exist_ok=True)
    title = (f"soak {args.minutes:g} min: {args.robots} robots at {args.rate:g} Hz "
             f"(loopback, shared 2-core machine)")
    plot(sampler.samples, windows, args.out / f"{args.name}_rss.png", title)
    (args.out / f"{args.name}.json").write_text(json.dumps({
        "args": {k: str(v) for k, v in vars(args).items()}, "rss_start_mb": rss_start,
        "rss_end_mb": rss_end, "windows": windows, "totals": totals,
        "samples": sampler.samples}, indent=1))
    console.print(f"wrote {args.out / args.name}_rss.png and {args.name}.json")


if __name__ == "__main__":
    main()
