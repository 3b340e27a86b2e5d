"""Concealed-effect suite of `tipforce diagnose` (simulated data): confusion matrix, pass rates.

Run: nice python bench/diagnose_suite.py --seeds 1 2 3 [--swab] [--out FILE.md]
Prints (and with --out writes) a Markdown section: one row per case and the confusion
matrix of the true effect against the effect ranked first.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.progress import track

from physics.discrepancy.suite import (
    SWAB_CASES,
    Outcome,
    confusion,
    default_cases,
    run_case,
    run_swab_case,
)

SHORT = {"coulomb_friction": "fric", "hysteresis": "hyst", "viscoelastic_relaxation": "relax",
         "nonlinear_stiffness": "stiff", "sensor_lag": "lag", "sensor_drift": "drift",
         "saturation": "sat", "parameter_error": "param", "none": "none"}


def table(outcomes: list[Outcome]) -> list[str]:
    """Return the per-case Markdown table."""
    lines = ["| case | seed | truth | ranked | held-out RMSE before → after | located | pass |",
             "|---|---|---|---|---|---|---|"]
    for o in outcomes:
        lines.append(
            f"| {o.case.name} | {o.case.seed} | {', '.join(o.case.truth)} | "
            f"{', '.join(o.ranked)} | {o.before:.3g} → {o.after:.3g} | {o.overlap:.2f} | "
            f"{'yes' if o.passed else '**no**'} |")
    return lines


def matrix(outcomes: list[Outcome]) -> list[str]:
    """Return the confusion matrix (single-effect cases) as Markdown."""
    labels, m = confusion(outcomes)
    used = [i for i in range(len(labels)) if m[i].sum() or m[:, i].sum()]
    head = "| true ↓ / ranked first → | " + " | ".join(SHORT[labels[i]] for i in used) + " |"
    lines = [head, "|---" * (len(used) + 1) + "|"]
    for i in used:
        lines.append(f"| {labels[i]} | " + " | ".join(str(m[i, j]) for j in used) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--swab", action="store_true", help="also run the swab replay cases")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    cases = default_cases(args.seeds)
    outcomes = [run_case(c) for c in track(cases, description="lumped cases")]
    lines = ["### Lumped cases (simulated)", "", *table(outcomes), "",
             f"Passed {sum(o.passed for o in outcomes)}/{len(outcomes)}; named (first, or both "
             f"in the top two) {sum(o.named for o in outcomes)}/{len(outcomes)}.", "",
             "Confusion matrix (single-effect lumped cases):", "", *matrix(outcomes), ""]
    if args.swab:
        swab = [run_swab_case(s, t) for s, t in track(SWAB_CASES, description="swab cases")]
        lines += ["### Swab cases (simulated trials, replayed with one effect off)", "",
                  *table(swab), "",
                  f"Named first: {sum(o.named for o in swab)}/{len(swab)}.", "",
                  *matrix(swab), ""]
    text = "\n".join(lines)
    Console().print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
