"""Concealed-effect suite of `tipforce diagnose` (simulated data): confusion matrix, pass rates.

Run: nice python bench/diagnose_suite.py --seeds 1 2 3 [--swab | --swab-only] [--out FILE.md]
Prints (and with --out writes) a Markdown section: one row per case and the confusion
matrix of the true effect against the effect ranked first. The swab cases
(physics/discrepancy/swab_suite.py) are trials simulated directly and diagnosed against
the swab replay with an effect concealed, null cases included; their table adds the
simulator patch and the replay's held-out RMSE before and after it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.progress import track

from physics.discrepancy.suite import Outcome, confusion, default_cases, run_case
from physics.discrepancy.swab_suite import SWAB_CASES, SwabOutcome, run_swab_case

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
    names = [SHORT.get(labels[i], labels[i]) for i in used]
    head = "| true ↓ / ranked first → | " + " | ".join(names) + " |"
    lines = [head, "|---" * (len(used) + 1) + "|"]
    for i in used:
        lines.append(f"| {labels[i]} | " + " | ".join(str(m[i, j]) for j in used) + " |")
    return lines


def swab_table(outcomes: list[SwabOutcome]) -> list[str]:
    """Return the swab cases' Markdown table, with the simulator patch."""
    lines = ["| case | regime | channel | truth | ranked | held-out RMSE before → after | "
             "simulator patch | replay held-out RMSE before → after | pass |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in outcomes:
        o, c = s.outcome, s.case
        lines.append(
            f"| {c.name} | {c.surface}×{c.tool} | {c.measured} | {c.truth} | "
            f"{', '.join(o.ranked)} | {o.before:.3g} → {o.after:.3g} | {s.patch_text} | "
            f"{s.patch_before:.3g} → {s.patch_after:.3g} | {'yes' if s.passed else '**no**'} |")
    return lines


def swab_section(outcomes: list[SwabOutcome]) -> list[str]:
    """Return the swab suite's Markdown lines: table, counts, confusion matrix."""
    nulls = [s for s in outcomes if s.case.null]
    rest = [s for s in outcomes if not s.case.null]
    return [
        *swab_table(outcomes), "",
        f"Null cases answering `none`: {sum(not s.false_alarm for s in nulls)}/{len(nulls)}. "
        f"Concealed effect ranked first: "
        f"{sum(s.outcome.ranked[0] == s.case.truth for s in rest)}/{len(rest)}; "
        f"engine held-out RMSE cut ≥ 20 %: {sum(s.outcome.improved for s in rest)}/{len(rest)}; "
        f"simulator patch cut the replay's held-out RMSE ≥ 20 %: "
        f"{sum(s.patched for s in rest)}/{len(rest)}; all three: "
        f"{sum(s.passed for s in rest)}/{len(rest)}.", "",
        "Confusion matrix (true → ranked first):", "", *matrix([s.outcome for s in outcomes]),
        ""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--swab", action="store_true", help="also run the swab cases")
    parser.add_argument("--swab-only", action="store_true", help="only the swab cases")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    lines: list[str] = []
    if not args.swab_only:
        cases = default_cases(args.seeds)
        outcomes = [run_case(c) for c in track(cases, description="lumped cases")]
        lines += ["### Lumped cases (simulated)", "", *table(outcomes), "",
                  f"Passed {sum(o.passed for o in outcomes)}/{len(outcomes)}; named (first, "
                  f"or both in the top two) {sum(o.named for o in outcomes)}/{len(outcomes)}.",
                  "", "Confusion matrix (single-effect lumped cases):", "", *matrix(outcomes),
                  ""]
    if args.swab or args.swab_only:
        swab = [run_swab_case(c) for c in track(SWAB_CASES, description="swab cases")]
        lines += ["### Swab suite (simulated)", "",
                  "Trials simulated directly by `tipforce simulate` (every default effect on), "
                  "diagnosed with `--nominal swab` whose replay has the named switch off "
                  "(or a parameter set wrong); two trials (seeds 3, 4) per case.", "",
                  *swab_section(swab)]
    text = "\n".join(lines)
    Console().print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
