"""Start-up time of the `tipforce` command line: `--help` and every command's `--help`.

Each row is the median (and min) wall time and the median CPU time (user + sys) of N fresh
`python -c "from app.cli import main; main()" … --help` processes run from the repository
root; the ratio column divides by the same run's bare interpreter start (`python -c pass`),
so the table stays readable on a loaded machine (CPU time is the steadier figure there).
Target (issue #15): at most 0.5 s per row.

    python bench/cli_start.py [--runs 7] [--max-depth 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

TARGET_S = 0.5


def command_paths(max_depth: int) -> list[list[str]]:
    """Every command path of the CLI (groups and their subcommands), root first."""
    import typer.main

    from app.cli import build

    root = typer.main.get_command(build())
    out: list[list[str]] = []

    def walk(cmd: Any, prefix: list[str]) -> None:
        out.append(prefix)
        # typer's groups have .commands (newer typer vendors click: no isinstance check).
        if hasattr(cmd, "commands") and len(prefix) < max_depth:
            for name, sub in cmd.commands.items():
                walk(sub, [*prefix, name])

    walk(root, [])
    return out


ROOT = Path(__file__).resolve().parents[1]
LAUNCH = [sys.executable, "-c", "from app.cli import main; main()"]


def console_script() -> list[str] | None:
    """The installed `tipforce` script beside this interpreter, if there is one."""
    script = Path(sys.executable).with_name("tipforce")
    return [str(script)] if script.exists() else None


def time_runs(argv: list[str], runs: int) -> tuple[list[float], list[float]]:
    """Wall times and CPU times (user + sys of the child) of fresh runs.

    CPU time is the steadier figure on a loaded machine: wall time includes waiting for a
    core that other work holds.
    """
    walls, cpus = [], []
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True,
                       cwd=ROOT)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return walls, cpus


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--max-depth", type=int, default=2)
    args = parser.parse_args()
    walls, cpus = time_runs([sys.executable, "-c", "pass"], args.runs)
    base = statistics.median(walls)
    print(f"load average {os.getloadavg()[0]:.1f}; bare interpreter start (python -c pass): "
          f"median {base * 1000:.0f} ms wall, {statistics.median(cpus) * 1000:.0f} ms CPU; "
          f"{args.runs} runs each\n")
    print("| command | wall median | wall min | CPU median | wall ratio to bare start "
          "| ≤ 0.5 s |")
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for path in command_paths(args.max_depth):
        walls, cpus = time_runs([*LAUNCH, *path, "--help"], args.runs)
        med = statistics.median(walls)
        worst = max(worst, med)
        label = " ".join(["tipforce", *path, "--help"])
        print(f"| `{label}` | {med * 1000:.0f} ms | {min(walls) * 1000:.0f} ms | "
              f"{statistics.median(cpus) * 1000:.0f} ms | {med / base:.1f}× | "
              f"{'yes' if med <= TARGET_S else 'NO'} |")
    # The same run's references for the root --help: the diagnose engine imported at start
    # as `physics/discrepancy/__init__.py` did before #15 (scipy.signal, scipy.stats,
    # pandas); and the console script, which in an editable (`pip install -e`) checkout
    # finds the packages through setuptools' editable finder (a regular install does not).
    refs = [("before #15: physics.discrepancy imported eagerly", [
        sys.executable, "-c",
        "import physics.discrepancy.api, physics.discrepancy.report; "
        "from app.cli import main; main()", "--help"])]
    script = console_script()
    if script:
        refs.append(("`tipforce` console script (editable install)", [*script, "--help"]))
    for label, argv in refs:
        walls, cpus = time_runs(argv, args.runs)
        print(f"| {label} | {statistics.median(walls) * 1000:.0f} ms | "
              f"{min(walls) * 1000:.0f} ms | {statistics.median(cpus) * 1000:.0f} ms | "
              f"{statistics.median(walls) / base:.1f}× | — |")
    print(f"\nslowest median {worst * 1000:.0f} ms (target {TARGET_S * 1000:.0f} ms)")


if __name__ == "__main__":
    main()
