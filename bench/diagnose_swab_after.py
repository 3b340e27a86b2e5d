"""Swab trials with an effect added afterwards (simulated): named first, patched by replay.

Run: nice python bench/diagnose_swab_after.py [--out FILE.md]
Cases: physics/discrepancy/swab_after.py (trials simulated directly by `tipforce
simulate`, every default effect on, seeds 3 and 4, full length; the recorded FSR channel
then changed by one effect written there). Each is diagnosed with `--nominal swab`
(every default effect on) and the simulator patch searched; a case passes when the effect
is ranked first, the engine's held-out RMSE falls ≥ 20 % and the patched replay is ≥ 33 %
closer to the recording on the held-out blocks.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.console import Console

from physics.discrepancy.swab_after import AFTER_CASES, PATCH_CLOSER, run_after_case
from physics.discrepancy.swab_patch import patch_summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    console = Console()
    start = time.perf_counter()
    lines = ["| effect added afterwards | truth | ranked | engine held-out RMSE before → after | "
             "simulator patch | replay held-out RMSE before → after | closer | s | pass |",
             "|---" * 9 + "|"]
    outs = []
    for case in AFTER_CASES:
        o = run_after_case(case)
        outs.append(o)
        what = patch_summary(o.patch).split(";")[0].removeprefix(" simulator patch: ")
        lines.append(f"| {case.name} | {case.truth} | {', '.join(o.ranked)} | "
                     f"{o.before:.3g} → {o.after:.3g} | {what} | "
                     f"{float(str(o.patch['holdout_rmse_before'])):.3g} → "
                     f"{float(str(o.patch['holdout_rmse_after'])):.3g} | "
                     f"{100 * o.closer:.0f} % | {o.seconds:.0f} | "
                     f"{'yes' if o.passed else '**no**'} |")
        console.print(lines[-1])
    lines += ["", f"Named first {sum(o.named for o in outs)}/{len(outs)}; engine cut ≥ 20 % "
                  f"{sum(o.improved for o in outs)}/{len(outs)}; patch ≥ "
                  f"{100 * PATCH_CLOSER:.0f} % closer {sum(o.closer >= PATCH_CLOSER for o in outs)}"
                  f"/{len(outs)}; all three {sum(o.passed for o in outs)}/{len(outs)}; "
                  f"{time.perf_counter() - start:.0f} s.", ""]
    console.print(lines[-2])
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
