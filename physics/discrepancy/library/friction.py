"""Dry friction: Coulomb, Stribeck, tanh-smoothed and Dahl (presliding), × normal force."""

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


class Friction(Effect):
    """Coulomb/Stribeck friction: a step of the force at v = 0, whatever the speed."""

    name = "coulomb_friction"
    order = 0
    static = True
    needs_motion = True
    rate = "independent"
    signature = "a slow stroke both ways (the step at v = 0 stays whatever the speed)"
    tells_apart: ClassVar[dict[str, str]] = {
        "hysteresis": "cycle at small amplitude, below the suspected stick radius, at two "
                      "speeds: friction (Dahl) saturates after a micro-slip, a hysteresis "
                      "loop keeps growing with amplitude",
        "saturation": "run the same stroke at two speeds: a clip is flat at one level, "
                      "friction adds the same step at v = 0 on top of a force that still "
                      "grows with speed",
        "viscoelastic_relaxation": "hold still after a stroke: friction keeps a constant "
                                   "stuck force, relaxation decays",
    }

    def bank(self, ctx: Context) -> list[Variant]:
        v, vs = ctx.prob.v, ctx.v_scale
        scales = vs * np.array([0.002, 0.006, 0.02, 0.06])
        bumps = vs * np.array([0.03, 0.1, 0.3])
        cols = [np.tanh(v / s) for s in scales]
        sgn = np.tanh(v / scales[0])
        cols += [np.exp(-((v / b) ** 2)) * sgn for b in bumps]
        names = [f"tanh(v/{s:.3g})" for s in scales] + [f"stribeck({b:.3g})" for b in bumps]
        # Presliding (Dahl/LuGre bristles): a stop operator whose radius is a micro-slip,
        # which keeps the stuck force through holds where sign(v) would drop to zero.
        radii = ctx.x_range * np.array([0.0005, 0.002, 0.006])
        stops = ctx.prob.per_file(lambda s: play_bank(s, radii), ctx.prob.x) / radii
        cols += [stops[:, i] for i in range(len(radii))]
        names += [f"presliding(r={r:.3g})" for r in radii]
        lb, ub = signed(len(cols), ctx.orient)
        if not ctx.has_damper:
            cols.append(v)
            names.append("viscous")
            lb, ub = np.append(lb, -np.inf), np.append(ub, np.inf)
        out = [variant(self.name, "sign/Stribeck bank", cols, names, (lb, ub))]
        if ctx.prob.nominal_kind == "swab":
            out.append(self._load_rate(ctx))
        if ctx.prob.normal is not None:
            fn = ctx.prob.normal
            out.append(variant(self.name, "load-dependent bank", [c * fn for c in cols],
                               [f"{n}*Fn" for n in names], (lb, ub)))
        return out

    def _load_rate(self, ctx: Context) -> Variant:
        """Dry friction inside a loaded body (foam cells): ∝ load, with the sign of its rate.

        An FSR embedded in a sponge carries more stress while the load rises than while it
        falls; the sign follows the load's rate, which in a stroke need not be the
        penetration's. Columns prediction × tanh(d prediction/dt / s), leading sign.
        """
        yh, dt = ctx.prediction, ctx.prob.dt
        rate = ctx.prob.per_file(lambda s: np.gradient(s, dt), yh)
        scale = float(np.percentile(np.abs(rate), 95)) or 1.0
        cols = [yh * np.tanh(rate / (f * scale)) for f in (0.01, 0.05, 0.2)]
        names = [f"load*tanh(rate/{f:g})" for f in (0.01, 0.05, 0.2)]
        return variant(self.name, "friction with the load's rate", cols, names,
                       signed(len(cols), 1.0))

    def plausible(self, coef: dict[str, float], ctx: Context) -> bool:
        """Whether some dry friction is in the fit, not only the viscous term.

        Without a damper in the nominal the bank carries a viscous column; alone, it is a
        missing damper (or, for a position output, a lag), never Coulomb friction.
        """
        return any(w != 0 for key, w in coef.items()
                   if key.startswith(f"{self.name}:") and "viscous" not in key)

    def forms(self, ctx: Context) -> list[Form]:
        prob, o, effect = ctx.prob, ctx.orient, self.name
        pos, neg = (0.0, np.inf) if o >= 0 else (-np.inf, 0.0)
        v, x, vs, xr = prob.v, prob.x, ctx.v_scale, ctx.x_range
        sgn = np.tanh(v / (1e-3 * vs))
        vcols, vn, vl, vu = ([v], ["Fv"], [-np.inf], [np.inf]) if not ctx.has_damper else (
            [], [], [], [])
        forms: list[Form] = [
            ("Coulomb + viscous", form(effect, "coulomb", [sgn, *vcols], ["Fc", *vn],
                                       [pos, *vl], [neg, *vu]), 0, 0),
            ("Stribeck", lambda s: form(effect, "stribeck", [sgn, np.exp(-(v / s) ** 2) * sgn,
                                        *vcols], ["Fc", "Fs-Fc", *vn], [pos, pos, *vl],
                                        [neg, neg, *vu], vs_m_per_s=s), 0.01 * vs, 0.5 * vs),
            ("tanh-smoothed Coulomb", lambda s: form(effect, "tanh", [np.tanh(v / s), *vcols],
                                                     ["Fc", *vn], [pos, *vl], [neg, *vu],
                                                     v_smooth=s), 1e-3 * vs, 0.2 * vs),
            ("Dahl (Coulomb with presliding stiffness)", lambda r: form(
                effect, "dahl", [prob.per_file(lambda s: play_bank(s, np.array([r]))[:, 0], x) / r,
                                 *vcols], ["Fc", *vn], [pos, *vl], [neg, *vu],
                presliding_m=r), 1e-4 * xr, 1e-2 * xr)]
        if prob.nominal_kind == "swab":
            yh = ctx.prediction
            rate = prob.per_file(lambda s: np.gradient(s, prob.dt), yh)
            rs = float(np.percentile(np.abs(rate), 95)) or 1.0
            forms.append(("friction with the load's rate (mu*load*tanh(rate/s))",
                          lambda s: form(effect, "load_rate", [yh * np.tanh(rate / s)],
                                         ["mu_load"], [0.0], [np.inf], rate_scale=s),
                          0.003 * rs, 0.5 * rs))
        if prob.normal is not None:
            fn = prob.normal
            forms.append(("Coulomb, load-dependent (mu*Fn)",
                          form(effect, "mu", [sgn * fn, *vcols], ["mu", *vn], [pos, *vl],
                               [neg, *vu]), 0, 0))
        return forms

    def finish(self, params: dict[str, float], ctx: Context) -> dict[str, float]:
        # Friction laws are stated for the force that drives the motion (Fc > 0).
        for key in ("Fc", "Fs-Fc", "mu"):
            if key in params:
                params[key] *= ctx.orient
        if "Fs-Fc" in params:
            params["Fs"] = params["Fc"] + params.pop("Fs-Fc")
        if "nominal.damper" in params:
            params["Fv"] = ctx.orient * params["nominal.damper"]
        return params

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        v = prob.v
        moving = np.abs(v) > 0.05 * (float(np.percentile(np.abs(v), 95)) or 1.0)
        up = float(np.mean(r0[moving & (v > 0)])) if np.any(moving & (v > 0)) else 0.0
        dn = float(np.mean(r0[moving & (v < 0)])) if np.any(moving & (v < 0)) else 0.0
        return (f"the nominal residual averages {g3(up)} while v>0 and {g3(dn)} while v<0, a "
                f"step of {g3(up - dn)} {prob.measured} at v=0 whatever the speed (Coulomb "
                f"level Fc={g3(params.get('Fc', params.get('mu', 0.0)))})")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        return (f"velocity of {d.prob.motion}", d.prob.v,
                "residual against velocity: a step at v = 0", False)


EFFECT = Friction()
