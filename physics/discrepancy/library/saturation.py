"""Clipping of the measured signal: hinges of the prediction above or below a level."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from physics.discrepancy.library.base import Context, Effect, Form, Variant, form, g3, variant
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

if TYPE_CHECKING:
    from physics.discrepancy.library.base import Diagnosed

#: A clip flattens the measured signal: beyond the level its slope against the prediction
#: is at most 1 − FLAT. A hinge that only bends the slope is a softening of the force
#: (friction, a soft spring), which other banks name.
FLAT = 0.7
#: ... and the prediction must pass the level by this many noise sigmas (90th percentile).
MIN_EXCESS = 4.0


def _level(name: str) -> float:
    """Return the level written in a hinge column's name, e.g. ``clip_hi(3.5)|late`` → 3.5."""
    return float(name.split("(", 1)[1].split(")", 1)[0])


class Saturation(Effect):
    """A clipped sensor: flat tops where the prediction keeps going."""

    name = "saturation"
    order = 6
    signature = "a stroke past the level with a wider-range sensor (flat tops)"
    tells_apart: ClassVar[dict[str, str]] = {
        "coulomb_friction": "run the same stroke at two speeds: a clip is flat at one level, "
                            "friction adds the same step at v = 0 on top of a force that "
                            "still grows with speed",
    }

    def bank(self, ctx: Context) -> list[Variant]:
        yhat, y = ctx.prediction, ctx.prob.y
        # Levels on the prediction's percentiles, and just inside the measured signal's own
        # extremes: a clip that only the largest peaks reach sits there.
        edge = 0.005 * (float(np.ptp(y)) or 1.0)
        hi = np.append(np.percentile(yhat, [70, 85, 93, 97, 99.5]), float(np.max(y)) - edge)
        lo = np.append(np.percentile(yhat, [0.5, 3, 7, 15, 30]), float(np.min(y)) + edge)
        up = [np.maximum(yhat - c, 0.0) for c in hi]
        down = [np.maximum(c - yhat, 0.0) for c in lo]
        up_n = [f"clip_hi({c:.3g})" for c in hi]
        down_n = [f"clip_lo({c:.3g})" for c in lo]
        bounds = {"hi": (-1.0, 0.0), "lo": (0.0, 1.0)}

        def bank(label: str, parts: list[tuple[str, list[F64], list[str]]]) -> Variant:
            cols = [c for _, cs, _ in parts for c in cs]
            names = [n for _, _, ns in parts for n in ns]
            lb = np.array([bounds[k][0] for k, cs, _ in parts for _ in cs])
            ub = np.array([bounds[k][1] for k, cs, _ in parts for _ in cs])
            return variant(self.name, label, cols, names, (lb, ub))

        # One side alone as well as both: a spurious hinge on one side (noise clipped at a
        # sensor's zero) must not sink a clean clip on the other in the plausibility check.
        return [bank("hinge bank", [("hi", up, up_n), ("lo", down, down_n)]),
                bank("upper hinges", [("hi", up, up_n)]),
                bank("lower hinges", [("lo", down, down_n)])]

    def plausible(self, coef: dict[str, float], ctx: Context) -> bool:
        """Whether the measured signal is flat where the hinges act (a clip, not a bend).

        Above the highest active upper hinge (below the lowest active lower one) the
        measured signal of a clipped sensor no longer follows the prediction: its slope
        against it is at most 1 − FLAT. Friction or a soft spring bends the force but it
        keeps rising. And the prediction goes well past the level there (MIN_EXCESS).
        """
        y, yhat = ctx.prob.y, ctx.prediction
        # The residual's white-noise floor (from its sample-to-sample steps).
        noise = float(np.median(np.abs(np.diff(y - yhat)))) / 0.6745 / np.sqrt(2.0)
        for side, sign in (("clip_hi", 1.0), ("clip_lo", -1.0)):
            active = [_level(k.split(":", 1)[1]) for k, w in coef.items()
                      if k.startswith(f"{self.name}:{side}") and abs(w) > 0.05]
            if not active:
                continue
            level = max(active) if sign > 0 else min(active)
            region = (yhat - level) * sign > 0
            if np.count_nonzero(region) < 20:
                continue
            yr = yhat[region]
            spread = float(np.var(yr))
            if spread <= 1e-12 * (float(np.mean(yr**2)) or 1.0):
                continue
            slope = float(np.mean((yr - yr.mean()) * (y[region] - y[region].mean()))) / spread
            if slope > 1.0 - FLAT:
                return False
            # The prediction must go clearly past where the clip begins (its first active
            # hinge): a clip that only trims its noise is no missing physics.
            start = min(active) if sign > 0 else max(active)
            beyond = (yhat - start) * sign
            if float(np.percentile(beyond[beyond > 0], 90)) < MIN_EXCESS * noise:
                return False
        return True

    def forms(self, ctx: Context) -> list[Form]:
        yh, effect = ctx.prediction, self.name
        lo_q, hi_q = np.percentile(yh, [0.5, 99.5])
        span = float(hi_q - lo_q) or 1.0
        mid = 0.5 * float(lo_q + hi_q)
        return [
            ("clip above", lambda c: form(effect, "clip_hi", [np.maximum(yh - (lo_q + c), 0)],
                                          ["w_hi"], [-1.0], [-FLAT], level=float(lo_q + c)),
             0.3 * span, 1.0 * span),
            ("clip below", lambda c: form(effect, "clip_lo", [np.maximum((hi_q - c) - yh, 0)],
                                          ["w_lo"], [FLAT], [1.0], level=float(hi_q - c)),
             0.3 * span, 1.0 * span),
            # A drive's current limit clips both ways, about the middle of the range.
            ("clip both ways", lambda c: form(
                effect, "clip_both", [np.maximum(yh - (mid + c), 0), np.maximum((mid - c) - yh, 0)],
                ["w_hi", "w_lo"], [-1.0, FLAT], [-FLAT, 1.0], level=float(mid + c),
                level_lo=float(mid - c)), 0.15 * span, 0.5 * span)]

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        y = prob.y
        top, bot = float(np.max(y)), float(np.min(y))
        at_top = float(np.mean(np.isclose(y, top, rtol=0, atol=1e-3 * (np.ptp(y) or 1.0))))
        return (f"the measured signal flattens at {g3(params.get('level', top))} while the "
                f"nominal model keeps going (to {g3(float(np.max(yhat0)))} / "
                f"{g3(float(np.min(yhat0)))}; {100 * at_top:.1f} % of samples at the maximum "
                f"{g3(top)}, minimum {g3(bot)}); the residual appears only beyond that level")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        return ("nominal prediction", d.selection.nominal.prediction,
                "residual against prediction", False)


EFFECT = Saturation()
