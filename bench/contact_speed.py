"""Time the contact chain and the sensors on a 15 s trial (4,500 samples) per regime.

Prints a table of CPU milliseconds per trial (median of repeats, one core, compiled)
and the ratio to real time; the baseline row is the trivial linear-spring chain (every
contact effect off) in the same run, so the ratios are same-run comparisons.

    python bench/contact_speed.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from rich.console import Console
from rich.table import Table

from physics.contact import simulate_contact, static_penetration
from physics.contact.probe import Probe
from physics.motion import tool_rotation
from physics.params import RegimeParams, load_regime
from physics.sensors import fsr_adc, true_tip_wrench_at_flange, wrist_ft

CONTACT_EFFECTS = ("stem_bending", "stem_viscoelastic", "sponge_nonlinear", "sponge_relaxation",
                   "sponge_hysteresis", "sponge_stiffening", "surface_texture",
                   "surface_compliance", "surface_viscoelastic", "impact_transients",
                   "stick_slip", "load_dependent_friction", "load_distribution")
TRIAL_S = 15.0


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # compile / warm caches
    runs = []
    for _ in range(repeats):
        t0 = time.process_time()  # CPU time: the machine is shared, wall time is noisy
        fn()
        runs.append(time.process_time() - t0)
    return 1e3 * float(np.median(runs))


def _stages(p: RegimeParams) -> dict[str, Callable[[], object]]:
    tilt = float(np.deg2rad(30.0))
    kin = Probe(depth=static_penetration(3.0, tilt, p), approach=1.0, hold=1.0,
                slide=TRIAL_S - 3.0, lift=1.0).kinematics()
    n = kin.t.size
    rot = np.broadcast_to(tool_rotation(tilt, 0.0), (n, 3, 3)).copy()
    acc = np.zeros((n, 3))
    res = simulate_contact(kin, p, np.random.default_rng(0))

    def contact() -> object:
        return simulate_contact(kin, p, np.random.default_rng(0))

    def sensors() -> object:
        true_tip_wrench_at_flange(kin, res, rot, p)
        wrist_ft(kin=kin, contact=res, rotation=rot, accel=acc, params=p,
                 rng=np.random.default_rng(0))
        return fsr_adc(t=kin.t, contact=res, params=p, rng=np.random.default_rng(0))

    def plan() -> object:
        return static_penetration(3.0, tilt, p)

    return {"contact": contact, "sensors": sensors, "static_penetration": plan}


def main() -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    rows = [("baseline: linear chain", load_regime(
        "wood", "standard", effects={e: False for e in CONTACT_EFFECTS}))]
    rows += [(f"{s} × {t}", load_regime(s, t)) for s, t in
             (("wood", "standard"), ("steel", "hard"), ("composite", "soft"))]
    table = Table(title=f"contact + sensors, {TRIAL_S:.0f} s trial at 300 Hz (one core)")
    for col in ("regime", "contact ms", "sensors ms", "total ms", "× baseline", "× real time",
                "static_penetration ms"):
        table.add_column(col, justify="right")
    base = None
    for name, p in rows:
        stages = _stages(p)
        c = _median_ms(stages["contact"], args.repeats)
        s = _median_ms(stages["sensors"], args.repeats)
        sp = _median_ms(stages["static_penetration"], args.repeats)
        total = c + s
        base = base or total
        table.add_row(name, f"{c:.1f}", f"{s:.1f}", f"{total:.1f}", f"{total / base:.2f}",
                      f"{TRIAL_S * 1e3 / total:.0f}", f"{sp:.2f}")
    Console(width=130).print(table)


if __name__ == "__main__":
    main()
