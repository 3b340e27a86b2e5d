"""Third, independent suite of `tipforce diagnose` (simulated) beside the real recordings.

Run: nice python bench/diagnose_suite3.py [--seeds 1] [--out FILE.md]
Cases come from physics/discrepancy/suite3.py (plants written from the physics without the
engine's code: a two-mass drive with play, a cable transmission with slack and bearing
friction, single ramp-and-holds of an elastomer, a drive at its current limit); the pass
rules are in that module's docstring. The real recordings for these plant forms (the
mis-tool instrument, input disc angle → jaw angle) are bench/diagnose_mistool.py's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.console import Console

from physics.discrepancy.suite3 import Outcome3, default_cases3, run_case3


def table(outcomes: list[Outcome3]) -> list[str]:
    """Return the per-case Markdown table."""
    lines = ["| family | case | truth | ranked | alternatives | decided by | play width / "
             "lost motion | held-out RMSE before → after | s | pass |", "|---" * 10 + "|"]
    for o in outcomes:
        c = o.case
        width = (f"{o.play_width:.4f} / {o.lost_motion:.4f}" if o.lost_motion > 0 else "—")
        lines.append(f"| {c.family} | {c.name} | {'/'.join(c.truth)} | {', '.join(o.ranked)} | "
                     f"{', '.join(o.alternatives) or '—'} | {o.decided_by or '—'} | {width} | "
                     f"{o.before:.3g} → {o.after:.3g} | {o.seconds:.1f} | "
                     f"{'yes' if o.passed else '**no**'} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    console = Console()
    start = time.perf_counter()
    outcomes = []
    for case in default_cases3(tuple(args.seeds)):
        outcomes.append(run_case3(case))
        o = outcomes[-1]
        console.print(f"{'ok ' if o.passed else 'NO '} {case.name}: {o.ranked}")
    nulls = [o for o in outcomes if o.case.effect == "none"]
    effects = [o for o in outcomes if o.case.effect != "none"]
    ramp = [o for o in effects if o.case.family == "ramp_hold"
            and o.case.effect == "viscoelastic_relaxation"]
    text = [*table(outcomes), "",
            f"Effect cases passed {sum(o.passed for o in effects)}/{len(effects)}; null cases "
            f"answering `none` {sum(o.passed for o in nulls)}/{len(nulls)}; single "
            f"ramp-and-hold relaxations named relaxation first "
            f"{sum(o.ranked[0] == 'viscoelastic_relaxation' for o in ramp)}/{len(ramp)}, drift "
            f"alone {sum(o.ranked[0] == 'sensor_drift' and not o.named for o in ramp)}/"
            f"{len(ramp)}; {time.perf_counter() - start:.0f} s.", ""]
    console.print("\n".join(text))
    if args.out:
        args.out.write_text("\n".join(text) + "\n")


if __name__ == "__main__":
    main()
