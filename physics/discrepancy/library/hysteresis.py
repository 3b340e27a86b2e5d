"""Rate-independent hysteresis: stop operators (Prandtl–Ishlinskii), a Jenkins element."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from physics.discrepancy.library.base import (
    Context,
    Effect,
    Form,
    Variant,
    form,
    g3,
    signed,
    variant,
)
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64, play_bank

if TYPE_CHECKING:
    from physics.discrepancy.library.base import Diagnosed


class Hysteresis(Effect):
    """A loop that jumps at every reversal and settles after some travel, at any rate."""

    name = "hysteresis"
    order = 1
    needs_motion = True
    rate = "independent"
    signature = "cycles at two rates (the loop area does not change with rate)"
    tells_apart: ClassVar[dict[str, str]] = {
        "viscoelastic_relaxation": "cycle at two rates 10× apart: a rate-independent loop "
                                   "keeps its area, relaxation's loop area changes with rate",
    }

    def is_static(self, prob: Problem) -> bool:
        return prob.nominal_kind != "swab"  # swab adds stops on the prediction

    def bank(self, ctx: Context) -> list[Variant]:
        # Radii start above the micro-slip of dry friction: material hysteresis changes over
        # a visible part of the stroke, which is what tells it apart from friction.
        radii = ctx.x_range * np.array([0.015, 0.03, 0.06, 0.12, 0.25, 0.4])
        bank = ctx.prob.per_file(lambda s: play_bank(s, radii), ctx.prob.x)
        cols = [bank[:, i] for i in range(len(radii))]
        out = [variant(self.name, "stop-operator bank", cols,
                       [f"stop(r={r:.3g})" for r in radii], signed(len(cols), ctx.orient))]
        if ctx.prob.nominal_kind == "swab":
            # Loops of the force itself (stops on the prediction): a sensor's own loop
            # trails its load (the FSR reads high on unloading), a loss factor of the
            # sponge's force leads it (more force while pressed further). One sign each.
            # Radii from 3 % of the range: a loop narrower than that is dry friction with
            # the load's rate (the friction bank), as on the deformation above.
            yr = float(np.ptp(ctx.prediction)) or 1.0
            fr = yr * np.array([0.03, 0.08, 0.2, 0.35])
            fb = ctx.prob.per_file(lambda s: play_bank(s, fr), ctx.prediction)
            cols = [fb[:, i] for i in range(len(fr))]
            for label, sign in (("trailing", -1.0), ("leading", 1.0)):
                out.append(variant(self.name, f"stop operators on the predicted signal, {label}",
                                   cols, [f"stopF(r={r:.3g})" for r in fr],
                                   signed(len(fr), sign)))
        return out

    def forms(self, ctx: Context) -> list[Form]:
        prob, o, effect = ctx.prob, ctx.orient, self.name
        pos, neg = (0.0, np.inf) if o >= 0 else (-np.inf, 0.0)
        x, xr = prob.x, ctx.x_range
        forms: list[Form] = [("Jenkins element (stop operator)", lambda r: form(
            effect, "stop", [prob.per_file(lambda s: play_bank(s, np.array([r]))[:, 0], x)],
            ["k_h"], [pos], [neg], radius=r), 0.01 * xr, 0.5 * xr)]
        if prob.nominal_kind == "swab":
            yh = ctx.prediction
            yr = float(np.ptp(yh)) or 1.0
            forms.append(("sensor play operator on the predicted signal", lambda r: form(
                effect, "stopF",
                [prob.per_file(lambda s: play_bank(s, np.array([r]))[:, 0], yh) / r],
                ["half_loop"], [-np.inf], [np.inf], radius_signal=r), 0.005 * yr, 0.3 * yr))
        return forms

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        return (f"the residual jumps at every reversal of {prob.motion} and settles after "
                f"about {g3(params.get('radius', 0.0))} of travel, at slow and fast strokes "
                f"alike (a rate-independent loop)")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        return (d.prob.motion, d.prob.x,
                "residual against deformation (colour: sign of velocity)", True)


EFFECT = Hysteresis()
