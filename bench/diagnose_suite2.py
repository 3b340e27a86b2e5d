"""Second, independent suite of `tipforce diagnose` (simulated) and the real recordings.

Run: nice python bench/diagnose_suite2.py [--seeds 1] [--out FILE.md] [--real-only]
Simulated cases come from physics/discrepancy/suite2.py (its own plants and excitations,
nothing shared with synthetic.py); each passes when the effect ranked first is the one
concealed (or one a physicist would accept: friction/hysteresis for a damper), and the
held-out RMSE drops by ≥ 20 %; a null case passes only with exactly `none`. Real
recordings (EMPS, in ../shared/data/real/emps) are reported in their own table; a
recording that is absent is listed as skipped with the path looked in.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

from rich.console import Console
from rich.progress import track

from physics.discrepancy.suite2 import Outcome2, default_cases2, run_case2

EMPS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / "emps"
FC, FV = 20.39, 203.5


def case_table(outcomes: list[Outcome2]) -> list[str]:
    """Return the per-case Markdown table."""
    lines = ["| family | case | drive | truth | ranked | alternatives | derivatives | "
             "held-out RMSE before → after | s | pass |", "|---" * 10 + "|"]
    for o in outcomes:
        c = o.case
        lines.append(
            f"| {c.family} | {c.name.split('/', 1)[1]} | {c.drive}-in | {'/'.join(c.truth)} | "
            f"{', '.join(o.ranked)} | {', '.join(o.alternatives) or '—'} | {o.derivatives} | "
            f"{o.before:.3g} → {o.after:.3g} | {o.seconds:.1f} | "
            f"{'yes' if o.passed else '**no**'} |")
    return lines


def family_table(outcomes: list[Outcome2]) -> list[str]:
    """Return pass rates per excitation family, null cases apart."""
    by: dict[str, list[Outcome2]] = defaultdict(list)
    for o in outcomes:
        by[o.case.family].append(o)
    lines = ["| family | effect cases passed | null cases answering `none` | all |",
             "|---|---|---|---|"]
    for fam, outs in by.items():
        eff = [o for o in outs if o.case.effect != "none"]
        null = [o for o in outs if o.case.effect == "none"]
        lines.append(f"| {fam} | {sum(o.passed for o in eff)}/{len(eff)} | "
                     f"{sum(o.passed for o in null)}/{len(null)} | "
                     f"{sum(o.passed for o in outs)}/{len(outs)} |")
    lines.append(f"| **total** | {sum(o.passed for o in outcomes if o.case.effect != 'none')}/"
                 f"{sum(o.case.effect != 'none' for o in outcomes)} | "
                 f"{sum(o.passed for o in outcomes if o.case.effect == 'none')}/"
                 f"{sum(o.case.effect == 'none' for o in outcomes)} | "
                 f"{sum(o.passed for o in outcomes)}/{len(outcomes)} |")
    return lines


def real_table() -> list[str]:
    """Diagnose the real recordings with a known effect; return their Markdown table."""
    from physics.discrepancy.api import diagnose_files

    lines = ["| recording | known effect | nominal | ranked | key parameters | alternatives | "
             "held-out RMSE before → after | pass |", "|---|---|---|---|---|---|---|---|"]
    runs = [("EMPS estimation", ("estimation.csv",)),
            ("EMPS estimation + validation", ("estimation.csv", "validation.csv"))]
    for name, files in runs:
        paths = [EMPS / f for f in files]
        if not all(p.exists() for p in paths):
            lines.append(f"| {name} | Coulomb friction | — | skipped: not found in {EMPS} | "
                         "| | | |")
            continue
        d = diagnose_files(paths, "lumped:mass,damper,offset", measured="force_N",
                           motion="qm_m")
        top = d.findings[0]
        fc, fv = top.parameters.get("Fc", float("nan")), top.parameters.get("Fv", float("nan"))
        ok = (top.effect == "coulomb_friction" and abs(fc - FC) <= 0.15 * FC
              and abs(fv - FV) <= 0.15 * FV)
        lines.append(
            f"| {name} (real) | Coulomb friction, Fc 20.39 N, Fv 203.5 N·s/m | "
            f"lumped:mass,damper,offset | {', '.join(f.effect for f in d.findings)} | "
            f"Fc {fc:.2f} N ({100 * (fc / FC - 1):+.1f} %), Fv {fv:.1f} N·s/m "
            f"({100 * (fv / FV - 1):+.1f} %) | "
            f"{', '.join(str(a['effect']) for a in d.alternatives) or '—'} | "
            f"{d.holdout_before:.3g} → {d.holdout_after:.3g} | {'yes' if ok else '**no**'} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--real-only", action="store_true")
    args = parser.parse_args()
    start = time.perf_counter()
    lines: list[str] = []
    if not args.real_only:
        cases = default_cases2(tuple(args.seeds))
        outcomes = [run_case2(c) for c in track(cases, description="suite2 cases")]
        lines += ["#### Pass rates per family (simulated)", "", *family_table(outcomes), "",
                  "#### Every case (simulated)", "", *case_table(outcomes), ""]
    lines += ["#### Real recordings", "", *real_table(), "",
              f"(whole run {time.perf_counter() - start:.0f} s)"]
    text = "\n".join(lines)
    Console().print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
