"""The tables of bench/stream_load.py: the engine alone, and the socket runs against it.

Each socket run's row (``stream_load._bench``) carries the robots' figures, the server's
CPU, the engine alone timed around it and the server's own model/tick counters; this
module turns them into the printed columns (definitions: stream_load.py's docstring).
"""

from __future__ import annotations

from typing import Any

from rich.table import Table


def kept(row: dict[str, Any], rate: float, frame: int) -> bool:
    """Return whether a run kept the robots' rate: ≥ 99 % of the offered samples per
    second over the measured window, and nothing dropped."""
    offered = row["robots"] * rate
    return row["dropped"] == 0 and row["samples_per_s"] >= 0.99 * offered


def engine_alone_table(eng: list[dict[str, Any]], frame: int) -> Table:
    """The engine table: one tick of every robot, batched against naive."""
    et = Table(title=f"engine alone: one tick = one {frame}-sample frame of every "
                     "robot (median, this process, no sockets)")
    for col in ("robots", "strategy", "tick ms", "µs/sample", "CPU µs/sample",
                "core share at rate", "naive/batched"):
        et.add_column(col, justify="right")
    for r in eng:
        b = next(x for x in eng if x["robots"] == r["robots"] and x["strategy"] == "batched")
        et.add_row(str(r["robots"]), r["strategy"], f"{r['tick_ms']:.2f}",
                   f"{r['us_per_sample']:.2f}", f"{r['cpu_us_per_sample']:.2f}",
                   f"{100 * r['core_share']:.0f}%",
                   f"{r['tick_ms'] / b['tick_ms']:.1f}×")
    return et


def load_table(rows: list[dict[str, Any]], eng: list[dict[str, Any]], rate: float,
               frame: int, duration: float) -> Table:
    """The socket runs: latency, lateness, server CPU per sample and its ratios."""
    table = Table(title=f"stream load: {rate:g} Hz, {frame} samples/frame, "
                        f"{duration:g} s per run")
    for col in ("server", "robots", "samples/s", "p50 ms", "p99 ms", "server p50/p99 ms",
                "late", "dropped", "frames/tick", "server CPU", "kernel share", "gen CPU",
                "loadavg", "µs CPU/sample steady (whole run)",
                "engine alone µs before / after", "× engine alone steady (whole run)",
                "engine paced µs (× it)", "in server: model / tick µs (× model)", "kept rate"):
        table.add_column(col, justify="right")
    engine_us = {e["robots"]: e["cpu_us_per_sample"] for e in eng
                 if e["strategy"] == "batched"}
    nan = float("nan")
    for r in rows:
        # CPU per *answered* sample: meaningless when (almost) nothing was answered.
        per = 1e6 * r["server_cpu_s"] / r["samples"] if r["samples"] else nan
        steady = (1e6 * r["steady_cpu_s"] / r["steady_samples"] if r.get("steady_samples")
                  else nan)
        # the mean of the engine alone right before and after this run (same core), else
        # the engine table's figure from the start of the bench
        around = r.get("engine_us")
        eng_us = sum(around) / 2 if around else engine_us.get(r["robots"])
        table.add_row(r["strategy"], str(r["robots"]), f"{r['samples_per_s']:,.0f}",
                      f"{r['p50_ms']:.2f}", f"{r['p99_ms']:.2f}",
                      f"{r['server_ms'].get('p50', nan):.2f} / "
                      f"{r['server_ms'].get('p99', nan):.2f}",
                      f"{r['late']}/{r['expected']}", str(r["dropped"]),
                      f"{r['server_ms'].get('frames_per_tick', nan):.1f}",
                      f"{100 * r['server_cpu']:.0f}%",
                      f"{100 * r.get('server_sys_share', nan):.0f}%",
                      f"{100 * r['gen_cpu_s'] / duration:.0f}%",
                      f"{r['load_before']:.1f}", f"{steady:.2f} ({per:.2f})",
                      f"{around[0]:.2f} / {around[1]:.2f}" if around else "—",
                      f"{steady / eng_us:.2f}× ({per / eng_us:.2f}×)" if eng_us else "—",
                      f"{r['engine_paced_us']:.2f} ({steady / r['engine_paced_us']:.2f}×)"
                      if r.get("engine_paced_us") else "—",
                      f"{r['server_ms']['model_us']:.2f} / {r['server_ms']['tick_us']:.2f} "
                      f"({steady / r['server_ms']['model_us']:.2f}×)"
                      if r["server_ms"].get("model_us") else "—",
                      "yes" if kept(r, rate, frame) else "no")
    return table


def held_lines(rows: list[dict[str, Any]], rate: float, frame: int) -> list[str]:
    """Per server: the largest robot count that kept the rate, and with nothing late."""
    lines = []
    for label in dict.fromkeys(r["strategy"] for r in rows):
        mine = [r for r in rows if r["strategy"] == label]
        held = [r for r in mine if kept(r, rate, frame)]
        on_time = [r["robots"] for r in held if r["late"] == 0]
        lines.append(f"{label}: largest robot count that kept the rate: "
                     f"{max(r['robots'] for r in held) if held else 'none'}; of those with "
                     f"nothing late: {max(on_time) if on_time else 'none'}")
    return lines
