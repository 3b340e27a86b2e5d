"""Loopback load on ``WS /v2/models/{name}/stream``: N robots at 300 Hz, 10 samples a frame.

The server runs in one process (uvicorn, one event loop plus the ONNX Runtime worker
thread) and the robots in others (bench/stream_robots.py: picows callbacks, binary
frames), so the load generator never shares the server's interpreter. Each robot sends a frame every
33.3 ms on its own schedule (random phase), waits for the estimates, and records

* latency: frame sent → estimates received (p50, p99 over all frames);
* late: estimates arrived after the robot's next frame was due (> one frame period
  after the frame's scheduled time), or the frame itself left more than one period late
  because the robot was still waiting;
* dropped: frames never answered within 1 s, or lost with a closed socket.

Server CPU is read from /proc (user + system time of the server process over the run).
"× engine alone" divides it by the engine's own CPU per sample (one tick of all robots,
no sockets), timed for 1 s on the server's core right before and right after the run.
"in server: model / tick" is the server's own count (thread CPU time) of its ONNX Runtime
step calls and of its whole stateful ticks, per stepped sample: the model's cost inside
the server, to set against the engine alone; the rest of the server's CPU is the sockets,
the event loop and the frame path. "(× model)" divides the server's CPU per sample by it:
unlike "× engine alone", both sides come from the same process in the same seconds, so it
does not move with the host's speed.
Each strategy gets a fresh server: ``batched`` (the engine), ``naive`` (recompute a full
window per sample, one call per frame) and optionally ``unbatched`` (state, one call per
frame). Inputs are synthetic raw samples around the model's normalisation; the backbone
is a randomly initialised FiLM LSTM of the production shape (2×64 LSTM, T=64): cost does
not depend on the weights.

    python bench/stream_load.py --robots 10,100,300,1000 --duration 10
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ROBOTS = Path(__file__).with_name("stream_robots.py")  # the load generator's process

from stream_cpu import (  # noqa: E402 - watching the server: CPU, py-spy, contention
    CpuSampler,
    busy_share,
    cpu_seconds,  # noqa: F401 - soak_stream.py reads it as stream_load.cpu_seconds
    cpu_times,
    idle_spinner,
    profile,
    robot_rx_on,
)
from stream_engine import engine_cpu_us, engine_paced_cpu_us, engine_table  # noqa: E402
from stream_report import engine_alone_table, held_lines, load_table  # noqa: E402
from stream_server import (  # noqa: E402 - the server's side of the benchmark
    MODEL,
    HttpProbe,
    export_backbone,
    server_latency,
    setup_registry,
    start_server,
)

from app.background import free_port  # noqa: E402
from app.streaming.cpu_latency import cpu_latency  # noqa: E402
from app.streaming.settings import StreamSettings  # noqa: E402

DEFAULT_FLOOR_S = StreamSettings.model_fields["min_tick_interval_s"].default


def run_load(port: int, robots: int, duration: float, rate: float, frame: int,
             generators: int, cpus: set[int] | None = None, client: str = "picows"
             ) -> dict[str, Any]:
    """Run the load in separate generator processes; merge their results."""
    url = f"ws://127.0.0.1:{port}/v2/models/{MODEL}/stream"
    shares = [robots // generators + (1 if g < robots % generators else 0)
              for g in range(generators)]
    procs = [subprocess.Popen([sys.executable, str(ROBOTS), "--url", url, "--robots",
                               str(n), "--duration", str(duration), "--rate", str(rate),
                               "--frame", str(frame), "--seed", str(g), "--client", client],
                              stdout=subprocess.PIPE) for g, n in enumerate(shares) if n]
    if cpus:
        for p in procs:
            os.sched_setaffinity(p.pid, cpus)
    results = [json.loads(p.communicate()[0].decode().strip().splitlines()[-1]) for p in procs]
    merged: dict[str, Any] = {k: sum(r[k] for r in results) for k in (
        "sent", "answered", "samples", "dropped", "late", "errors", "open_failed",
        "expected", "gen_cpu_s")}
    merged["active_s"] = max(r["active_s"] for r in results)
    merged["window"] = [max(r["window"][0] for r in results),
                        min(r["window"][1] for r in results)]
    # Percentiles of merged processes: the worst generator's (conservative).
    for k in ("p50_ms", "p99_ms", "max_ms"):
        merged[k] = max(r[k] for r in results)
    return merged


def main() -> None:
    """Run every strategy × robot count and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=300.0)
    ap.add_argument("--frame", type=int, default=10)
    ap.add_argument("--robots", default="10,100,300,1000")
    ap.add_argument("--strategies", default="batched,naive")
    ap.add_argument("--naive-max", type=int, default=300,
                    help="skip the naive server above this many robots (it saturates)")
    ap.add_argument("--generators", type=int, default=1, help="load processes")
    ap.add_argument("--client", choices=("picows", "asyncio"), default="picows",
                    help="the robots' WebSocket client: picows callbacks, or asyncio streams "
                         "(the earlier robots; they need about 1.5× the CPU)")
    ap.add_argument("--window", type=int, default=64)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--ws", default="picows",
                    help="server stacks to compare, comma-separated: sansio, websockets, "
                         "wsproto (uvicorn's ASGI WebSocket implementations), picows (the "
                         "app's callback path in uvicorn), granian; or a uvicorn ws class")
    ap.add_argument("--pin", action="store_true",
                    help="server on CPU 0, load generators on the other CPUs (the robots "
                         "are other machines in a deployment)")
    ap.add_argument("--server-workers", type=int, default=1,
                    help="server processes (uvicorn workers; batching is per process)")
    ap.add_argument("--engine-only", action="store_true",
                    help="only time the engine's ticks in this process (no sockets)")
    ap.add_argument("--engine", action=argparse.BooleanOptionalAction, default=True,
                    help="the engine table first (batched and naive); the engine alone is timed "
                         "around each batched socket run either way")
    ap.add_argument("--offload", action=argparse.BooleanOptionalAction, default=None,
                    help="ONNX Runtime in a worker thread (TIPFORCE_STREAM_OFFLOAD); "
                    "default: the server's (offload unless it runs on one core)")
    ap.add_argument("--cpu-latency-us", type=int, default=None,
                    help="hold a PM QoS CPU latency request for the whole bench and set the "
                         "server's TIPFORCE_STREAM_CPU_LATENCY_US (0: idle cores poll)")
    ap.add_argument("--tick-floor-s", type=float,
                    default=float(os.environ.get("TIPFORCE_STREAM_MIN_TICK_INTERVAL_S",
                                                 DEFAULT_FLOOR_S)),
                    help="the server's TIPFORCE_STREAM_MIN_TICK_INTERVAL_S (and the paced "
                         "engine's tick interval)")
    ap.add_argument("--coalesce-reads", action=argparse.BooleanOptionalAction, default=None,
                    help="the server's TIPFORCE_STREAM_COALESCE_READS: read the sockets in "
                         "one burst per tick under load; default: the server's (on)")
    ap.add_argument("--http-probe-hz", type=float, default=0.0,
                    help="GET /v2/health/live this often during each run and report its "
                         "latency (what a dashboard sees under stream load)")
    ap.add_argument("--idle-spinner", action="store_true",
                    help="a SCHED_IDLE busy loop on CPU 0 for the whole bench (another "
                         "process): the core never halts, as with the kernel's idle=poll; "
                         "a diagnostic of the VM's idle penalty, not a setting of the server")
    ap.add_argument("--steer-robot-rx", action="store_true",
                    help="with --pin: run the robots' loopback TCP receive on their cores "
                         "(RPS on lo for the run, root), as when they are other machines; "
                         "otherwise each answer's send also runs it on the server's core")
    ap.add_argument("--profile", type=Path, default=None,
                    help="py-spy the server during each run into DIR/<server>_<robots>")
    ap.add_argument("--profile-format", choices=("flamegraph", "raw"), default="flamegraph")
    args = ap.parse_args()
    if args.steer_robot_rx and not (args.pin and args.server_workers == 1):
        ap.error("--steer-robot-rx needs --pin and one server process (the robots' cores)")
    os.environ["TIPFORCE_STREAM_MIN_TICK_INTERVAL_S"] = str(args.tick_floor_s)  # the server's
    if args.coalesce_reads is not None:
        os.environ["TIPFORCE_STREAM_COALESCE_READS"] = str(args.coalesce_reads).lower()
    if args.cpu_latency_us is not None:  # the server holds it too (its own setting)
        os.environ["TIPFORCE_STREAM_CPU_LATENCY_US"] = str(args.cpu_latency_us)
    with idle_spinner(args.idle_spinner), cpu_latency(args.cpu_latency_us):
        _bench(args)  # the engine-alone timings run under both too


def _bench(args: argparse.Namespace) -> None:
    """Run the engine table and the socket runs of ``main``'s arguments."""
    from rich.console import Console

    console = Console(width=170)
    share = busy_share()
    console.print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; a "
                  f"busy loop at this process's priority got {100 * share:.0f}% of one core")
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        backbone = export_backbone(Path(tmp) / "backbone", args.window)
        counts = [int(v) for v in args.robots.split(",")]
        eng = engine_table(backbone, counts, args.frame, args.rate) if args.engine else []
        if eng:
            console.print(engine_alone_table(eng, args.frame))
        if args.engine_only:
            return
        setup_registry(data, backbone)
        runs = [(st, ws, n) for st in args.strategies.split(",")
                for ws in args.ws.split(",") for n in counts]
        for strategy, ws, n in runs:
            if strategy == "naive" and n > args.naive_max:
                continue
            port = free_port()
            server = start_server(data, port, strategy, offload=args.offload, ws=ws,
                                  workers=args.server_workers)
            gen_cpus: set[int] | None = None
            # One process: pinned as it would own a core. With several, uvicorn starts
            # the workers after this call, and they should spread over the cores anyway:
            # not pinned (the label says so).
            pinned = args.pin and args.server_workers == 1
            if pinned:
                os.sched_setaffinity(server.pid, {0})
                gen_cpus = set(range(1, os.cpu_count() or 2))
            load0 = os.getloadavg()[0]
            # the engine alone on the server's core, right before (and after) this run
            core = {0} if pinned else None
            engine_before = (engine_cpu_us(backbone, n, args.frame, cpus=core)
                             if strategy == "batched" else None)
            spies = [profile(server.pid, args.profile / f"{ws}_{strategy}_{n}", args.duration,
                             args.profile_format, gen_cpus)] if args.profile else []
            try:
                (u0, s0), w0 = cpu_times(server.pid), time.perf_counter()
                sampler = CpuSampler(server.pid)
                probe = HttpProbe(port, args.http_probe_hz) if args.http_probe_hz else None
                with robot_rx_on(gen_cpus if args.steer_robot_rx else None), \
                        probe or contextlib.nullcontext():
                    res = run_load(port, n, args.duration, args.rate, args.frame,
                                   args.generators, gen_cpus, args.client)
                if probe is not None:
                    res["http_probe_ms"] = probe.summary()
                u1, s1 = cpu_times(server.pid)
                cpu_s = (u1 - u0) + (s1 - s0)
                # the kernel's part (socket syscalls: on loopback a send also runs the
                # receiving side's TCP stack), which no server code change can remove
                res["server_sys_share"] = (s1 - s0) / cpu_s if cpu_s else float("nan")
                lo, hi = res["window"]
                # samples due in the window: every robot's frames (answered ones counted)
                res["steady_cpu_s"] = sampler.between(lo, hi)
                res["steady_samples"] = res["samples"] * (hi - lo) / args.duration
                cpu = cpu_s / (time.perf_counter() - w0)
                res["server_ms"] = server_latency(port)
            finally:
                for spy in spies:
                    spy.wait(timeout=60)
                server.terminate()
                server.wait(timeout=30)
            if engine_before is not None:
                res["engine_us"] = [engine_before,
                                    engine_cpu_us(backbone, n, args.frame, cpus=core)]
                # and paced as the server ran it: its frames per tick, one tick per floor
                per_tick = round(res["server_ms"].get("frames_per_tick", n))
                res["engine_paced_us"] = engine_paced_cpu_us(
                    backbone, per_tick, args.frame, args.tick_floor_s, cpus=core)
            row = {"strategy": _label(args, ws, strategy, pinned),
                   "robots": n, "server_cpu": cpu,
                   "server_cpu_s": cpu_s, "load_before": load0,
                   # over the time the robots were actually sending (≥ --duration)
                   "samples_per_s": res["samples"] / max(res["active_s"], args.duration),
                   **res}
            rows.append(row)
    console.print(load_table(rows, eng, args.rate, args.frame, args.duration))
    for line in held_lines(rows, args.rate, args.frame):
        console.print(line)
    for r in rows:
        if (h := r.get("http_probe_ms")) and h["n"]:
            console.print(f"{r['strategy']} {r['robots']}: HTTP probe ({h['n']} GETs) p50 "
                          f"{h['p50']:.2f} / p99 {h['p99']:.2f} / max {h['max']:.2f} ms")
    if args.json:
        args.json.write_text(json.dumps({"socket": rows, "engine": eng, "busy_share": share,
                                         "load": os.getloadavg()[0]}, indent=1))


def _label(args: argparse.Namespace, ws: str, strategy: str, pinned: bool) -> str:
    """A run's name in the tables: the stack, the strategy and every non-default setting."""
    parts = [f"{ws} {strategy}",
             {None: "", True: "(offload)", False: "(inline)"}[args.offload],
             "+idle spinner" if args.idle_spinner else "",
             {None: "", True: "+coalesced reads", False: "(reads per frame)"}[
                 args.coalesce_reads],
             f"floor {1000 * args.tick_floor_s:g} ms"
             if args.tick_floor_s != DEFAULT_FLOOR_S else "",
             "+robot rx steered" if args.steer_robot_rx else "",
             f"×{args.server_workers} procs" if args.server_workers > 1 else "",
             "pinned" if pinned else ""]
    return " ".join(p for p in parts if p)


if __name__ == "__main__":
    main()
