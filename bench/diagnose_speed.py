"""Speed of `tipforce diagnose` on 10 trials (target ≤ 60 s on 2 cores).

Run: nice python bench/diagnose_speed.py [--trials 10]
Wall and CPU seconds (CPU tells what a quiet machine would take when others share the
cores). Times, in the same run: the swab nominal alone (10 replays) against the whole swab
diagnosis (nothing concealed, then the fsr lag concealed: the simulator patch search),
and the lumped nominal fit alone against the whole lumped diagnosis of 10 simulated 40 s
recordings. Data are simulated here (setup, not timed).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from physics.discrepancy.api import diagnose_files, diagnose_recordings, frame_recording
from physics.discrepancy.nominal import lumped_problem, parse_nominal
from physics.discrepancy.swab import nominal_effects, replay
from physics.discrepancy.synthetic import Case, simulate
from physics.simulate import simulate_trial
from physics.trial import read_trial, write_trial

TARGET_S = 60.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--only", choices=("swab", "lumped"), default=None,
                        help="time one nominal kind only")
    args = parser.parse_args()
    n = args.trials
    rows: list[tuple[str, float, float, float]] = []
    if args.only != "lumped":
        rows += swab_rows(n)
    if args.only != "swab":
        rows += lumped_rows(n)
    table = Table(title=f"tipforce diagnose — {n} trials (target ≤ {TARGET_S:.0f} s)")
    for col in ("case", "nominal only, s", "diagnosis, s", "ratio", "diagnosis CPU, s",
                "≤ target (wall)"):
        table.add_column(col)
    for name, b, d, c in rows:
        table.add_row(name, f"{b:.1f}", f"{d:.1f}", f"{d / b:.1f}×", f"{c:.1f}",
                      "yes" if d <= TARGET_S else "NO")
    Console().print(table)


def swab_rows(n: int) -> list[tuple[str, float, float, float]]:
    """Time the swab nominal and diagnosis on n simulated wood × standard trials."""
    rows: list[tuple[str, float, float, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for i in range(n):
            trial = simulate_trial("wood", "standard", seed=100 + i)
            paths.append(write_trial(trial, Path(tmp) / f"trial_{i:04d}.parquet"))
        start = time.perf_counter()
        for p in paths:
            replay(read_trial(p), effects=nominal_effects(None), overrides={})
        base = time.perf_counter() - start
        start, cpu = time.perf_counter(), time.process_time()
        diagnose_files(paths, "swab")
        rows.append((f"swab, {n} trials", base, time.perf_counter() - start,
                     time.process_time() - cpu))
        # With an effect concealed the simulator patch search replays every trial per
        # candidate (at most MAX_PATCH_STEPS × MAX_CANDIDATES times).
        start, cpu = time.perf_counter(), time.process_time()
        diagnose_files(paths, "swab", effects="-fsr_lag")
        rows.append((f"swab, {n} trials, -fsr_lag (patch search)", base,
                     time.perf_counter() - start, time.process_time() - cpu))
    return rows


def lumped_rows(n: int) -> list[tuple[str, float, float, float]]:
    """Time the lumped nominal and diagnosis on n simulated 40 s recordings."""
    rows: list[tuple[str, float, float, float]] = []
    recs = []
    for i in range(n):
        sim = simulate(Case("drift", (("sensor_drift", "linear"),), seed=200 + i))
        recs.append(frame_recording(sim.frame, name=f"rec{i}", measured="force", motion="x"))
    spec = parse_nominal("lumped:mass,damper,spring,offset")[1]
    assert spec is not None
    start = time.perf_counter()
    lumped_problem(recs, spec, holdout=0.25)
    base = time.perf_counter() - start
    start, cpu = time.perf_counter(), time.process_time()
    diagnose_recordings(recs, "lumped:mass,damper,spring,offset", measured="force", motion="x")
    rows.append((f"lumped, {n} × 40 s at 500 Hz", base, time.perf_counter() - start,
                 time.process_time() - cpu))
    return rows


if __name__ == "__main__":
    main()
