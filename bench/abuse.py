"""Hostile-input probes (issue 33) against a served app, with a robot and a health check running.

Starts `tipforce serve` in a child process (SQLite, a randomly initialised FiLM LSTM, the
default limits and budgets), then replays the probes of issue 33, bounded so the whole run
takes a minute or two, while two well-behaved clients run from their own loopback
addresses: a health check (`GET /v2/health/live` every 20 ms) and a robot with a read key
streaming 10-sample frames at 30 frames/s. Each probe comes from an address of its own
(127.0.0.x), so one probe's budget is not another's. Prints one row per probe (what was
sent, the statuses seen, the documented one), the server's RSS before / peak / after, the
p99 of the health check and of the robot's round trips (late: over the 33 ms frame period),
whether any answer was a 5xx or held a traceback, and how much the server logged.

    python bench/abuse.py [--artifacts DIR] [--scale 1.0]

``--scale`` shrinks or grows the probes' sizes and counts (1.0: the sizes of the issue,
bounded: 61 MiB JSON bombs, 5·10⁶-row Parquet, 10⁶-column CSV, 300 stream opens, 4,000
requests with a fresh Authorization header, 1,500 unimplemented gRPC calls).
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from abuse_clients import MIB, Server, Watch, watch_in_child
from abuse_links import (
    fragments,
    grpc_unimplemented,
    header_bypass,
    metric_names,
    odd_digits,
    stream_digits,
    stream_lockout,
)
from abuse_probes import (
    Bench,
    Probe,
    Row,
    chunked_upload,
    csv_columns,
    json_bomb,
    parquet_rows,
    three_bodies,
    upload_without_key,
)
from http_infer import MODEL, export_random, prepare

DEMO_MODEL = "tipforce-lstm"  # what `tipforce demo` registers (as @production)

#: Each probe: what it sends, the probe, the documented answer, and how to tell it came.
PROBES: list[tuple[str, Probe, str, Callable[[Counter[str]], bool]]] = [
    ("gzip JSON bomb (61 KiB → 61 MiB)", json_bomb, "413", lambda s: set(s) == {"413"}),
    ("3 × 57 MiB JSON at once", three_bodies, "413", lambda s: set(s) == {"413"}),
    ("Parquet 5·10⁶ rows (write key)", parquet_rows, "413", lambda s: set(s) == {"413"}),
    ("CSV 10⁶ columns (write key)", csv_columns, "422", lambda s: set(s) == {"422"}),
    ("30 MiB multipart, no key", upload_without_key, "401", lambda s: set(s) == {"401"}),
    ("200 MB chunked: key / no key", chunked_upload, "413, 401",
     lambda s: s == Counter({"413": 1, "401": 1})),
    ("300 anonymous stream opens", stream_lockout, "64 opened, rest 1013; others open",
     lambda s: s["opened"] <= 64 and s["keyed robot: opened"] == 1
     and s["other address: opened"] == 1),
    ("4,000 GETs, fresh Basic header", header_bypass, "429 after the burst",
     lambda s: s["429"] > 0),
    ("2,000 infers, random names", metric_names, "404; /metrics bounded",
     lambda s: set(k for k in s if not k.startswith("/")) <= {"404", "429"}),
    ("odd digits (REST)", odd_digits, "400", lambda s: set(s) == {"400"}),
    ("odd digits (stream open)", stream_digits, "error bad_open",
     lambda s: set(s) == {"error bad_open"}),
    ("1,500 unimplemented gRPC calls", grpc_unimplemented,
     "UNIMPLEMENTED, then RESOURCE_EXHAUSTED",
     lambda s: s["RESOURCE_EXHAUSTED"] + s["UNIMPLEMENTED"] == sum(
         v for k, v in s.items() if not k.startswith("logged"))),
    ("20 × unfinished 15 MiB fragment", fragments, "1009; not UTF-8: 1007",
     lambda s: s["closed 1009"] == sum(v for k, v in s.items() if k.startswith("closed"))
     and s["not UTF-8: closed 1007"] == 1),
]




def _within(values: list[float], at: list[float], window: tuple[float, float]
            ) -> list[float]:
    """Return the samples taken while a probe ran."""
    return [v for v, t in zip(values, at, strict=False) if window[0] <= t <= window[1]]


def p99(values: list[float]) -> float:
    """Return the 99th percentile (nan when empty)."""
    return float(np.percentile(values, 99)) if values else float("nan")


def main() -> None:
    """Run the probes and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", choices=("serve", "demo"), default="serve",
                    help="`tipforce serve` with a random model, or `tipforce demo` (it "
                         "simulates, trains for 0.2 min and adapts before serving)")
    ap.add_argument("--artifacts", type=Path, help="an export (default: a random FiLM LSTM)")
    ap.add_argument("--scale", type=float, default=1.0, help="probe sizes and counts × this")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="tipforce-abuse-") as tmp:
        root = Path(tmp)
        if args.target == "demo":
            server = Server(root / "data", root / "server.log", demo=True)
            model, writer = DEMO_MODEL, server.key
            reader = writer  # the demo prints one admin key
        else:
            model, (writer, reader) = MODEL, _serve_keys(root, args.artifacts)
            server = Server(root / "data", root / "server.log")
        spawn = multiprocessing.get_context("spawn")
        stop, (results, child_end) = spawn.Event(), spawn.Pipe(duplex=False)
        watcher = spawn.Process(target=watch_in_child,
                                args=(server.url, model, reader, stop, child_end))
        try:
            bench = Bench(server=server, model=model, writer=writer, reader=reader,
                          scale=args.scale)
            bench.prebuild()
            watcher.start()
            time.sleep(6)  # the watcher started, its robot's stream open, the model loaded
            rss_before = server.rss_peak = server.rss()
            log_start = server.log_bytes()
            rows = [run_probe(bench, *p) for p in PROBES]
            time.sleep(3)  # settle
            rss_after = server.rss()
            stop.set()
            watch: Watch = results.recv()
            watcher.join(timeout=30)
        finally:
            stop.set()
            server.stop()
        log = server.log_path.read_bytes()[log_start:].decode(errors="replace")
        print(f"\ntarget: tipforce {args.target}")
        report(rows, watch, rss_before, server.rss_peak, rss_after, log)


def _serve_keys(root: Path, artifacts: Path | None) -> tuple[str, str]:
    """Register a model for `tipforce serve`; return an admin and a read key."""
    from registry.config import DB_FILENAME, sqlite_url
    from registry.services import Database, LocalArtifactStore, Registry

    writer = prepare(root / "data", artifacts or export_random(root / "export"))
    db = Database.from_url(sqlite_url(root / "data" / DB_FILENAME))
    reader = Registry(db, LocalArtifactStore(root / "data" / "artifacts")).create_api_key(
        name="robot", scopes=["read"], created_by="bench")[1]
    db.dispose()
    return writer, reader


def run_probe(bench: Bench, name: str, probe: Probe, expected: str,
              check: Callable[[Counter[str]], bool]) -> Row:
    """Run one probe; its RSS peak and time window go in its row."""
    server = bench.server
    start = time.perf_counter()
    peak, server.rss_peak = server.rss_peak, server.rss()
    try:
        seen, bodies = probe(bench)
    except Exception as exc:  # a bench: report the probe that broke, go on
        seen, bodies = Counter({f"{type(exc).__name__}: {exc}"[:60]: 1}), []
    end = time.perf_counter()
    row = Row(name, expected, seen, end - start, check(seen), bodies, (start, end),
              server.rss_peak)
    server.rss_peak = max(peak, server.rss_peak)
    print(f"  {name}: {dict(seen)}", flush=True)
    return row


def report(rows: list[Row], watch: Watch, before: int, peak: int, after: int,
           log: str) -> None:
    """Print the table and the verdict lines."""
    print(f"\n{'probe':<34} {'documented':<36} {'ok':<3} {'s':>5} {'RSS':>5} "
          f"{'health':>6} {'robot':>6}  seen")
    print(f"{'':<34} {'':<36} {'':<3} {'':>5} {'peak':>5} {'p99 ms':>6} {'p99 ms':>6}")
    for r in rows:
        seen = ", ".join(f"{k}×{v}" for k, v in r.seen.items())
        health = p99(_within(watch.health_ms, watch.health_at, r.window))
        robot = p99(_within(watch.robot_ms, watch.robot_at, r.window))
        print(f"{r.probe:<34} {r.expected:<36} {'✓' if r.ok else '✗':<3} "
              f"{r.seconds:5.1f} {(r.rss_peak - before) / MIB:+5.0f} {health:6.1f} "
              f"{robot:6.1f}  {seen}")
    five = sum(v for r in rows for k, v in r.seen.items() if k.startswith("5"))
    traceback = any("Traceback" in b for r in rows for b in r.bodies)
    late = sum(ms > 1000 / 30 for ms in watch.robot_ms)
    print(f"\nRSS before {before / MIB:.0f} MiB, peak {peak / MIB:.0f} MiB "
          f"(+{(peak - before) / MIB:.0f}), after {after / MIB:.0f} MiB "
          f"({(after - before) / MIB:+.0f})")
    print(f"health check: {len(watch.health_ms)} GETs, p99 {p99(watch.health_ms):.1f} ms, "
          f"max {max(watch.health_ms, default=float('nan')):.1f} ms, "
          f"statuses {dict(watch.health_codes)}")
    print(f"robot stream: {len(watch.robot_ms)} frames, p99 {p99(watch.robot_ms):.1f} ms, "
          f"{late} late (> 33 ms), errors {watch.robot_errors[:3]}")
    print(f"5xx answers: {five}; traceback in an answer: {traceback}; server log "
          f"{len(log.encode())} B, tracebacks in it: {log.count('Traceback')}, ERROR lines: "
          f"{sum('ERROR' in line for line in log.splitlines())}")
    kinds = Counter(line[24:90] for line in log.splitlines() if line[:2] == "20")
    for text, count in kinds.most_common(8):
        print(f"  log ×{count}: {text}")


if __name__ == "__main__":
    main()
