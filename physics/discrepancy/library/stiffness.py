"""Static nonlinearity of the deformation: polynomial and contact-power (Hertz) terms."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from physics.discrepancy.library.base import (
    Context,
    Effect,
    Form,
    Variant,
    form,
    free_bounds,
    variant,
)
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

if TYPE_CHECKING:
    from physics.discrepancy.library.base import Diagnosed


class Stiffness(Effect):
    """Nonlinear stiffness: the residual is one curved function of x, loading or unloading."""

    name = "nonlinear_stiffness"
    order = 3
    static = True
    needs_motion = True
    signature = "a slow stroke over the full range (one curved line, both ways)"
    tells_apart: ClassVar[dict[str, str]] = {
        "saturation": "drive past the suspected level with a second, wider-range sensor: a "
                      "clip is flat there, a softening spring keeps rising",
        "sensor_drift": "repeat the same stroke at the start and the end of the session: "
                        "drift moves it, a stiffness curve is the same both times",
    }

    def bank(self, ctx: Context) -> list[Variant]:
        x = ctx.prob.x
        centre, scale = float(np.median(x)), ctx.x_range / 2
        z = (x - centre) / scale
        cols = [z**2, z**3, z**4]
        names = ["x^2", "x^3", "x^4"]
        if float(np.min(x)) >= -0.02 * ctx.x_range:  # a one-sided deformation (penetration)
            pos = np.maximum(x, 0.0) / (2 * scale)
            cols += [pos**1.5, pos**2.5]
            names += ["x^1.5", "x^2.5"]
        return [variant(self.name, "power bank", cols, names, free_bounds(len(cols)))]

    def forms(self, ctx: Context) -> list[Form]:
        x, xr, effect = ctx.prob.x, ctx.x_range, self.name
        c, h = float(np.median(x)), xr / 2
        z = (x - c) / h
        forms: list[Form] = [("cubic polynomial", form(
            effect, "cubic", [z**2, z**3], ["k2", "k3"], [-np.inf] * 2, [np.inf] * 2,
            x_centre=c, x_scale=h), 0, 0)]
        if float(np.min(x)) >= -0.02 * xr:
            forms.append(("power law k*x^n", lambda n: form(
                effect, "power", [(np.maximum(x, 0) / h) ** n], ["k_n"], [-np.inf], [np.inf],
                n=n, x_scale=h), 1.05, 4.0))
        return forms

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        x = prob.x
        z = (x - np.median(x)) / (np.ptp(x) or 1.0)
        coef = np.polyfit(z, r0, 3)
        expl = 1.0 - float(np.var(r0 - np.polyval(coef, z))) / (float(np.var(r0)) or 1.0)
        return (f"the residual is a curved function of {prob.motion}: a cubic in it explains "
                f"{100 * expl:.0f} % of the residual variance, the same while loading and "
                f"unloading")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        return (d.prob.motion, d.prob.x,
                "residual against deformation (colour: sign of velocity)", True)


EFFECT = Stiffness()
