"""Issue #30's measurement: `tipforce calibrate` on concealed differences (simulated data).

For each concealed difference of tests/calibration/recordings.py (an FSR lag, a sponge
relaxation, a sponge 40 % softer, and nothing), write ten "real" recordings of steel ×
standard through the public trial format, run the calibration with K = 5 against the
demo's served backbone (trained here once, as `tipforce demo` trains it, when ``--model``
is not given), and print one table: each row's held-out RMSE and the done-when ratios.

    python bench/calibrate_suite.py --work /tmp/calsuite --out docs/results/calibrate

Every figure is on simulated recordings: the "real" ones come from a generator the
calibration code never imports, with physics the nominal simulator lacks.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.calibration.recordings import CONCEALED, write_recordings  # noqa: E402

ROWS = ("nominal_z0", "nominal_adapted", "calibrated_z0", "calibrated_adapted", "real_only",
        "nominal_sim_z0", "nominal_sim_adapted", "nominal_sim_z", "calibrated_z_z0",
        "calibrated_z_adapted")
GAIN = 0.25  # done-when: calibrated_adapted beats nominal_adapted and real_only by 25 %
NULL_TOL = 0.05  # … and with nothing concealed stays within 5 % of nominal_adapted


def served_backbone(work: Path, minutes: float) -> Path:
    """Train and export the demo's backbone once (the paper benchmark, seed 0)."""
    from rich.console import Console

    from app.demo import DemoConfig, benchmark_dir, simulate, train_and_export

    out = work / "served_backbone"
    if (out / "artifacts.json").exists():
        return out
    cfg = DemoConfig(minutes=minutes)
    bench = simulate(cfg, benchmark_dir(cfg, work), Console())
    train_and_export(cfg, bench, out, Console())
    return out


def verdict(case: str, rmse: dict[str, float]) -> str:
    cal, nom, real = rmse["calibrated_adapted"], rmse["nominal_adapted"], rmse["real_only"]
    if case == "none":
        ok = abs(cal / nom - 1.0) <= NULL_TOL
        return f"{'met' if ok else 'not met'} (within {NULL_TOL:.0%}: {cal / nom - 1:+.1%})"
    ok = cal <= (1 - GAIN) * nom and cal <= (1 - GAIN) * real
    return (f"{'met' if ok else 'not met'} ({1 - cal / nom:+.1%} vs nominal_adapted, "
            f"{1 - cal / real:+.1%} vs real_only)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/calsuite"))
    ap.add_argument("--out", type=Path, default=None, help="write README.md + plots here")
    ap.add_argument("--model", type=Path, default=None, help="served artifact set")
    ap.add_argument("--cases", default=",".join(CONCEALED))
    ap.add_argument("--minutes", type=float, default=3.0, help="the served backbone's budget")
    ap.add_argument("--epochs", type=int, default=12, help="each calibration backbone's")
    ap.add_argument("--recordings", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from training.calibrate.pipeline import CalibrateConfig, run

    args.work.mkdir(parents=True, exist_ok=True)
    model = args.model or served_backbone(args.work, args.minutes)
    results: dict[str, dict[str, Any]] = {}
    for case in args.cases.split(","):
        real = args.work / f"real-{case}"
        if not real.exists():
            write_recordings(real, case, n=args.recordings)
        out = args.work / f"calibration-{case}-s{args.seed}"
        start = time.perf_counter()
        run(CalibrateConfig(real_dir=real, out=out, model=model, seed=args.seed,
                            epochs=args.epochs, nominal_mix=True))
        doc = json.loads((out / "report.json").read_text())
        doc["wall_seconds"] = time.perf_counter() - start
        results[case] = doc
        print(f"{case}: {doc['wall_seconds']:.0f} s", flush=True)

    lines = ["| concealed | found | " + " | ".join(f"`{r}`" for r in ROWS) +
             " | minutes | done-when |", "|---|---|" + "---:|" * (len(ROWS) + 1) + "---|"]
    for case, doc in results.items():
        rmse = {r["name"]: r["test_rmse"] for r in doc["rows"]}
        found = ", ".join([e["effect"] for e in doc["effects"]] +
                          [f"{k}={v:g}" for k, v in doc["simulator"]["set"].items()]) or "–"
        lines.append(f"| {case} | {found} | " + " | ".join(f"{rmse[r]:.2f}" for r in ROWS) +
                     f" | {doc['wall_seconds'] / 60:.1f} | {verdict(case, rmse)} |")
    table = "\n".join(lines)
    print(table)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        for case in results:
            src = args.work / f"calibration-{case}-s{args.seed}"
            shutil.copy(src / "heldout_trial.png", args.out / f"{case}.png")
            shutil.copy(src / "report.json", args.out / f"{case}.json")
        (args.out / "table.md").write_text(table + "\n")


if __name__ == "__main__":
    main()
