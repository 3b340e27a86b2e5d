"""Simulator speed: simulated seconds per wall-clock second on one core (target ≥ 100×).

Usage: ``nice python bench/sim_speed.py [--trials 3]``. Prints one table per run: for
every regime the simulated and wall time of whole trials (``simulate_trial``), and for
the baseline regime the time of each stage, all as ratios to real time measured in the
same run. The first trial (numba compilation, caches) is excluded as a warm-up. The CPU
columns (process time) are the one-core cost: on a shared machine wall time also counts
the time spent waiting for a core, so the verdict uses CPU time (on a quiet machine the
two agree). Stage rows: the baseline regime, wall time.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, as the target says

import argparse  # noqa: E402
import time  # noqa: E402

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from physics.benchmark import trial_seed  # noqa: E402
from physics.trial import SURFACES, TOOLS, regime_name  # noqa: E402

TARGET = 100.0


def _stages(seed: int) -> tuple[float, dict[str, float]]:
    """Run one baseline trial stage by stage; return its length and each stage's wall time.

    The contact chain and the joint loop are one stage: the simulator solves them
    together by fixed-point passes (``physics.simulate.close_the_loop``).
    """
    from physics.motion import plan_trial
    from physics.params import load_regime
    from physics.robot.arm import solve_path
    from physics.simulate import assemble, close_the_loop, sensor_channels, streams

    times: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        times[name] = times.get(name, 0.0) + now - clock
        clock = now

    rngs = streams(seed)
    p = load_regime("wood", "standard").draw(rngs["params"])
    lap("parameters")
    plan = plan_trial(p, rngs["motion"])
    lap("motion plan")
    q_ref, frames = solve_path(plan.flange_position, plan.rotation, p)
    lap("inverse kinematics")
    path, contact, arm, passes = close_the_loop(plan, p, seed, q_ref, frames)
    lap("contact chain ⇄ dynamics + control")
    _, ft, fsr = sensor_channels(path, contact, p, rngs)
    lap("sensors")
    assemble(path, contact, arm, ft, fsr)
    lap("assemble table")
    times[f"(closed-loop passes: {passes})"] = float("nan")
    return float(plan.kin.t[-1]), times


def main() -> None:
    """Time the simulator and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=3, help="timed trials per regime")
    args = parser.parse_args()
    from physics.simulate import simulate_trial

    simulate_trial("wood", "standard", seed=999)  # warm-up: numba compile / load caches
    table = Table(title="simulator speed, one core (× real time = simulated s / elapsed s)")
    for col in ("regime / stage", "trials", "simulated [s]", "wall [s]", "× real time (wall)",
                "CPU [s]", "× real time (CPU)", "≥ 100× (CPU)"):
        table.add_column(col, justify="right" if col != "regime / stage" else "left")
    total_sim = total_wall = total_cpu = 0.0
    for surface in SURFACES:
        for tool in TOOLS:
            sim = wall = cpu = 0.0
            for i in range(args.trials):
                start, start_cpu = time.perf_counter(), time.process_time()
                trial = simulate_trial(surface, tool, seed=trial_seed(0, surface, tool, i))
                wall += time.perf_counter() - start
                cpu += time.process_time() - start_cpu
                sim += float(trial.frame["t"].iloc[-1])
            total_sim, total_wall, total_cpu = total_sim + sim, total_wall + wall, total_cpu + cpu
            table.add_row(regime_name(surface, tool), str(args.trials), f"{sim:.1f}",
                          f"{wall:.2f}", f"{sim / wall:.0f}×", f"{cpu:.2f}", f"{sim / cpu:.0f}×",
                          "yes" if sim / cpu >= TARGET else "NO")
    ratio = total_sim / total_wall
    table.add_row("[b]all regimes[/b]", str(9 * args.trials), f"{total_sim:.1f}",
                  f"{total_wall:.2f}", f"[b]{ratio:.0f}×[/b]", f"{total_cpu:.2f}",
                  f"[b]{total_sim / total_cpu:.0f}×[/b]",
                  "yes" if total_sim / total_cpu >= TARGET else "NO",
                  end_section=True)
    sim, stages = 0.0, dict[str, float]()
    for i in range(args.trials):
        length, times = _stages(trial_seed(0, "wood", "standard", i))
        sim += length
        for k, v in times.items():
            stages[k] = stages.get(k, 0.0) + v
    for name, wall in stages.items():
        if wall != wall:  # NaN: an annotation row (the last trial's pass count)
            table.add_row(f"  {name}", "", "", "", "", "", "", "")
            continue
        table.add_row(f"  {name}", str(args.trials), f"{sim:.1f}", f"{wall:.3f}",
                      f"{sim / wall:.0f}×", "", "", "")
    Console(width=150).print(table)


if __name__ == "__main__":
    main()
