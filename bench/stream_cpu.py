"""Watching the stream server during bench/stream_load.py: CPU time, py-spy, contention.

CPU seconds of the server's process tree are read from /proc (once, or sampled in a
thread so the measured window can be cut out of the run); ``profile`` attaches py-spy
for the measured window; ``busy_share`` says how much of a core this machine gives a
busy loop now (other jobs on a shared machine); ``idle_spinner`` keeps CPU 0 from
halting, as a diagnostic; ``robot_rx_on`` moves the robots' loopback TCP receive onto
their own cores.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator, Set
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def cpu_seconds(pid: int) -> float:
    """Return user + system CPU seconds of a process and its live descendants."""
    return sum(cpu_times(pid))


def cpu_times(pid: int) -> tuple[float, float]:
    """Return (user, system) CPU seconds of a process and its live descendants."""
    stats: dict[int, tuple[int, float, float]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                f = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            tck = os.sysconf("SC_CLK_TCK")
            stats[int(d.name)] = (int(f[1]), int(f[11]) / tck, int(f[12]) / tck)
    user, system, todo = 0.0, 0.0, [pid]
    while todo:
        p = todo.pop()
        _, u, s = stats.get(p, (0, 0.0, 0.0))
        user, system = user + u, system + s
        todo.extend(c for c, (ppid, _, _) in stats.items() if ppid == p)
    return user, system


class CpuSampler:
    """Sample a process tree's CPU time every ``period`` s (wall clock), in a thread.

    The server's CPU per sample is taken over the measured window only (every robot
    open, frames due): the whole run also holds the robots' connects and opens, the
    ramp and the closes, which are per-stream costs, not per-sample ones.
    """

    def __init__(self, pid: int, period: float = 0.05) -> None:
        import threading

        self.pid, self.period = pid, period
        self.points: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _tree(self) -> list[Path]:
        kids = {self.pid}
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except OSError:
                    continue
                if ppid == self.pid:
                    kids.add(int(d.name))
        return [Path(f"/proc/{p}/stat") for p in kids]

    def _run(self) -> None:
        tck, files, n = os.sysconf("SC_CLK_TCK"), self._tree(), 0
        while not self._stop.wait(self.period):
            n += 1
            if n % 20 == 0:  # worker processes may start late
                files = self._tree()
            total = 0.0
            for f in files:
                try:
                    fields = f.read_text().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                total += (int(fields[11]) + int(fields[12])) / tck
            self.points.append((time.time(), total))

    def between(self, t0: float, t1: float) -> float:
        """Return the CPU seconds spent between two wall-clock instants (interpolated)."""
        self._stop.set()
        self._thread.join()
        ts, cs = np.array([p[0] for p in self.points]), np.array([p[1] for p in self.points])
        if len(ts) < 2 or t0 < ts[0] or t1 > ts[-1]:
            return float("nan")
        return float(np.interp(t1, ts, cs) - np.interp(t0, ts, cs))


def profile(pid: int, stem: Path, duration: float, fmt: str, cpus: set[int] | None
            ) -> subprocess.Popen[bytes]:
    """Sample a server (and its worker processes) with py-spy for the load's measured window.

    ``fmt`` is py-spy's format: ``flamegraph`` (an .svg) or ``raw`` (collapsed stacks in
    a .txt that bench/stream_flame.py totals); one tracer per process, so one per run.
    It starts after the robots' ramp and stays off the server's core when it is pinned.
    """
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = stem.with_suffix(".svg" if fmt == "flamegraph" else ".txt")
    cmd = ["py-spy", "record", "--pid", str(pid), "--subprocesses", "--native",
           "--rate", "250", "--duration", str(int(duration)), "--format", fmt,
           "--output", str(out)]
    spy = subprocess.Popen(["sh", "-c", f"sleep 3 && exec {' '.join(cmd)}"],
                           stdout=subprocess.DEVNULL)
    if cpus:
        os.sched_setaffinity(spy.pid, cpus)
    return spy


def busy_share(seconds: float = 2.0) -> float:
    """Return the share of one core a pure-Python busy loop gets now (machine contention)."""
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        pass
    return (time.process_time() - c0) / (time.perf_counter() - t0)


# The lowest scheduling class: it runs only when CPU 0 would otherwise idle, and any other
# task preempts it at once; its CPU time is not the server's (nor the engine's).
_SPINNER = """
import os
os.sched_setaffinity(0, {0})
os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
while True:
    pass
"""


@contextmanager
def idle_spinner(enabled: bool) -> Iterator[None]:
    """A SCHED_IDLE busy loop on CPU 0 in its own process while the block runs (if enabled).

    The core never halts, as with the kernel's ``idle=poll``: a diagnostic of the VM's idle
    penalty (docs/results/streaming.md), not a setting of the server.
    """
    spinner = subprocess.Popen([sys.executable, "-c", _SPINNER]) if enabled else None
    try:
        yield
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()


# Loopback's receive queues: RPS (receive packet steering) masks, hex CPU bitmaps.
_LO_RPS = Path("/sys/class/net/lo/queues")


@contextmanager
def robot_rx_on(cpus: Set[int] | None) -> Iterator[None]:
    """Steer loopback's receive processing to ``cpus`` while the block runs (None: no-op).

    On loopback, a send runs the receiving socket's whole TCP input (and the receiver's
    wake-up) inside the sender's system call: each answer the server sends also does the
    robot's receive, on the server's core (perf: 7.6-9.6 % of the server's CPU at 300
    robots). A deployment's robots receive on their own machines. RPS on ``lo`` queues
    that work to the robots' cores instead, as the kernel's own steering would for a NIC;
    the masks are restored afterwards. Needs root (the sysfs files), says so otherwise.
    """
    if cpus is None:
        yield
        return
    files = sorted(_LO_RPS.glob("rx-*/rps_cpus"))
    if not files:
        raise SystemExit(f"--steer-robot-rx: no {_LO_RPS}/rx-*/rps_cpus (kernel without RPS)")
    before = {f: f.read_text().strip() for f in files}
    mask = f"{sum(1 << c for c in cpus):x}"
    try:
        for f in files:
            f.write_text(mask)
    except PermissionError as e:
        raise SystemExit(f"--steer-robot-rx needs root to write {e.filename}") from e
    try:
        yield
    finally:
        for f, old in before.items():
            f.write_text(old)
