"""A dead band: the output ignores the input within ±r of a centre, then follows at the ratio.

Clearance around a neutral position (a centring spring with a gap, a valve's overlap) or
a sensor's turn-on threshold. Memoryless: the band sits at the same input on the way up
and on the way down, which is what tells it from play (backlash), whose standstill
follows every reversal wherever it happens. With the ratio k the output is
k·(x − c) − k·clip(x − c, −r, r); the clip columns enter with the sign that lowers the
output's slope, summed weight at most the ratio. For the swab, the FSR's turn-on
threshold: the reading stays at zero until its load passes r (min(prediction, r)).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from physics.discrepancy.events import motion_noise, reversals
from physics.discrepancy.library.backlash import (
    MIN_REVERSALS,
    NOISE_RADII,
    has_ratio,
    standstill_ok,
)
from physics.discrepancy.library.base import Context, Effect, Form, Variant, form, g3, signed
from physics.discrepancy.library.base import variant as make_variant
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

if TYPE_CHECKING:
    from physics.discrepancy.library.base import Diagnosed

#: Half-widths of the band on the grid, as shares of the stroke (or of the prediction).
RADII = (0.01, 0.02, 0.04, 0.07, 0.12, 0.2)


def centre(ctx: Context) -> float:
    """Return the band's centre: the middle of the stroke (2–98 % range)."""
    lo, hi = np.percentile(ctx.prob.x, [2, 98])
    return float(0.5 * (lo + hi))


class DeadZone(Effect):
    """A dead band around a centre (lumped) or a turn-on threshold of the sensor (swab)."""

    name = "dead_zone"
    order = 9
    needs_motion = True
    static = True
    rate = "independent"
    signature = "a slow stroke through the centre (flat there, the same both ways)"
    tells_apart: ClassVar[dict[str, str]] = {
        "backlash": "reverse at two positions away from the centre: play stands still after "
                    "every reversal wherever it happens, a dead band only around its centre",
        "nonlinear_stiffness": "a slow stroke through the centre at small amplitude: a dead "
                               "band is flat there (no output at all), a soft spring still "
                               "moves",
        "saturation": "a stroke that stays near the centre: a dead band is flat there, a clip "
                      "only at the ends of the range",
    }

    def is_static(self, prob: Problem) -> bool:
        return prob.nominal_kind != "swab"  # the threshold acts on the prediction

    def admits(self, ctx: Context) -> bool:
        """Whether a ratio maps motion to output and the motion crosses back and forth."""
        return has_ratio(ctx.prob) and reversals(ctx.prob) >= MIN_REVERSALS

    def _columns(self, ctx: Context, radii: F64) -> list[F64]:
        if ctx.prob.nominal_kind == "swab":
            yh = ctx.prediction
            return [np.minimum(np.maximum(yh, 0.0), r) for r in radii]
        z = ctx.prob.x - centre(ctx)
        return [np.clip(z, -r, r) for r in radii]

    def _scale(self, ctx: Context) -> float:
        if ctx.prob.nominal_kind == "swab":
            return float(np.ptp(ctx.prediction)) or 1.0
        return ctx.x_range

    def bank(self, ctx: Context) -> list[Variant]:
        radii = self._scale(ctx) * np.asarray(RADII, dtype=np.float64)
        if ctx.prob.nominal_kind != "swab":
            # A band no wider than the motion's noise only filters that noise.
            radii = radii[radii >= NOISE_RADII * motion_noise(ctx.prob)]
        if not len(radii):
            return []
        orient = 1.0 if ctx.prob.nominal_kind == "swab" else ctx.orient
        return [make_variant(self.name, "dead-band bank", self._columns(ctx, radii),
                             [f"band(r={r:.3g})" for r in radii], signed(len(radii), -orient))]

    def plausible(self, coef: dict[str, float], ctx: Context) -> bool:
        """Whether the band flattens the output at its centre and never turns it back."""
        return standstill_ok(coef, ctx, self.name, span=1.0)

    def forms(self, ctx: Context) -> list[Form]:
        effect = self.name
        orient = 1.0 if ctx.prob.nominal_kind == "swab" else ctx.orient
        lo, hi = (-np.inf, 0.0) if orient >= 0 else (0.0, np.inf)
        span = self._scale(ctx)
        return [("dead band", lambda r: form(effect, "band",
                                             self._columns(ctx, np.array([r])), ["w_band"],
                                             [lo], [hi], half_width=r,
                                             **({} if ctx.prob.nominal_kind == "swab"
                                                else {"centre": centre(ctx)})),
                 0.003 * span, 0.3 * span)]

    def finish(self, params: dict[str, float], ctx: Context) -> dict[str, float]:
        params["band_width"] = 2.0 * params.get("half_width", 0.0)
        k = params.get("nominal.spring", params.get("nominal.gain", 0.0))
        if k:
            params["flatten_share"] = -params.get("w_band", 0.0) / k
        return params

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        r = params.get("half_width", 0.0)
        if prob.nominal_kind == "swab":
            return (f"the measured signal stays at its rest value until the prediction passes "
                    f"{g3(r)} (a turn-on threshold), on loading and unloading alike")
        c = params.get("centre", 0.0)
        return (f"the output is flat for {prob.motion} within {g3(c - r)}…{g3(c + r)} (band "
                f"width {g3(2 * r)}) and follows at the ratio outside it, the same on the way "
                f"up and down (no loop)")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        return (d.prob.motion, d.prob.x,
                "residual against the input (colour: sign of velocity): one S-curve", True)


EFFECT = DeadZone()
