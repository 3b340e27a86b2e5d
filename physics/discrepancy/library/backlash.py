"""Play (backlash, lost motion) between the motion and the measured output.

A gear or cable transmission with play: after every reversal of the input the output
stands still until the play is taken up, then follows at the transmission ratio k. With a
play operator P_r (half-width r) the output is k·P_r[x] = k·x − k·(x − P_r[x]): the stop
operators of the hysteresis bank again, but with the opposite sign (the output trails the
input instead of leading it) and a total weight of at most the ratio itself (the output
may stand still, never run backwards). Its width does not depend on the speed, which is
what tells it from a lagging sensor, whose error is τ·dF/dt.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from physics.discrepancy.events import motion_noise, reversals
from physics.discrepancy.library.base import Context, Effect, Form, Variant, form, g3, signed
from physics.discrepancy.library.base import variant as make_variant
from physics.discrepancy.problem import Problem
from physics.discrepancy.reversal import standstill, width_by_speed
from physics.discrepancy.signals import F64, play_bank

if TYPE_CHECKING:
    from physics.discrepancy.library.base import Diagnosed

#: Half-widths of the play on the bank's grid, as shares of the stroke (2–98 % range).
RADII = (0.004, 0.008, 0.016, 0.03, 0.05, 0.08, 0.12)
#: After a reversal the output may run backwards by at most this share of the lost motion
#: (encoder steps, a stop of tiny radius standing in for a square wave): an output that runs
#: back further is no play.
MAX_BACKWARDS = 0.15
#: Play is offered when the motion reverses at least this often.
MIN_REVERSALS = 2
#: ... and its half-width is at least this many noise sigmas of the motion.
NOISE_RADII = 3.0
#: Right after a reversal the output's slope must at least halve (summed stop weight ≥ this
#: share of the ratio). A smaller trailing loop is a sensor's hysteresis, not lost motion.
MIN_STANDSTILL = 0.5


def ratio(coef: dict[str, float], prob: Problem) -> float:
    """Return the fitted transmission ratio (spring term, or the swab replay's gain)."""
    for name in ("spring", "gain"):
        if name in prob.free.names:
            return coef.get(name, 0.0)
        if name in prob.refit.names:
            return prob.refit.values[name] + coef.get(f"refit:{name}", 0.0)
    return 0.0


def _radius(label: str) -> float:
    """Return the radius written in a column label, e.g. ``play(r=0.0315)|late`` → 0.0315."""
    return float(label.split("r=", 1)[1].split(")", 1)[0])


def standstill_ok(coef: dict[str, float], ctx: Context, effect: str, span: float = 2.0) -> bool:
    """Return whether stop weights make the output stand still and never run backwards.

    ``span`` is the travel over which a column of radius r takes up: 2r for a play
    operator (from one side of the gap to the other), r for a dead band (from its centre).
    """
    k = ratio(coef, ctx.prob) or (1.0 if ctx.prob.nominal_kind == "swab" else 0.0)
    if k == 0:
        return False
    terms = [(span * _radius(key.split(":", 1)[1]), abs(w)) for key, w in coef.items()
             if key.startswith(f"{effect}:") and w != 0]
    big = abs(k)
    total = sum(w for _, w in terms)
    if total < MIN_STANDSTILL * big:
        return False
    lost = sum(w * s for s, w in terms) / big
    lowest = min(big * s - sum(w * min(s, si) for si, w in terms) for s, _ in terms)
    return lowest >= -MAX_BACKWARDS * big * lost


def has_ratio(prob: Problem) -> bool:
    """Return whether the nominal maps the motion to the output through a ratio."""
    return prob.nominal_kind == "swab" or "spring" in prob.free.names + prob.refit.names


class Backlash(Effect):
    """Play: the output stands still after every reversal for a travel that ignores speed."""

    name = "backlash"
    order = 8
    needs_motion = True
    rate = "independent"
    signature = ("strokes at two speeds with reversals (the output waits for the same input "
                 "travel at both)")
    tells_apart: ClassVar[dict[str, str]] = {
        "sensor_lag": "run the same stroke at two speeds 5× apart: the play's width (input "
                      "travel before the output moves) stays, a lag's error grows 5×; and "
                      "hold the input after a reversal: a lag settles, play stays put",
        "coulomb_friction": "repeat at two load levels: play keeps its width, a lost motion "
                            "held by friction in a compliant transmission (2·Fc/k) grows "
                            "with the load",
        "hysteresis": "reverse at small amplitude, inside the play: the output does not move "
                      "at all, a hysteresis loop still moves with a reduced slope",
        "dead_zone": "reverse at two positions away from the centre: play stands still after "
                     "every reversal wherever it happens, a dead band only around its centre",
    }

    def is_static(self, prob: Problem) -> bool:
        return prob.nominal_kind != "swab"  # swab: play on the prediction

    def admits(self, ctx: Context) -> bool:
        """Whether a ratio maps motion to output and the motion reverses (play shows there)."""
        return has_ratio(ctx.prob) and reversals(ctx.prob) >= MIN_REVERSALS

    def _radii(self, ctx: Context) -> F64:
        if ctx.prob.nominal_kind == "swab":
            return (float(np.ptp(ctx.prediction)) or 1.0) * np.asarray(RADII, dtype=np.float64)
        # A play no wider than the motion's noise only filters that noise: not offered.
        radii = ctx.x_range * np.asarray(RADII, dtype=np.float64)
        return radii[radii >= NOISE_RADII * motion_noise(ctx.prob)]

    def _signal(self, ctx: Context) -> F64:
        # The swab replay predicts a sensor reading: the play acts on the predicted signal.
        return np.asarray(ctx.prediction if ctx.prob.nominal_kind == "swab" else ctx.prob.x,
                          dtype=np.float64)

    def bank(self, ctx: Context) -> list[Variant]:
        radii = self._radii(ctx)
        if not len(radii):
            return []
        cols = ctx.prob.per_file(lambda s: play_bank(s, radii), self._signal(ctx))
        orient = 1.0 if ctx.prob.nominal_kind == "swab" else ctx.orient
        return [make_variant(self.name, "play operators (lagging)",
                             [cols[:, i] for i in range(len(radii))],
                             [f"play(r={r:.3g})" for r in radii], signed(len(radii), -orient))]

    def plausible(self, coef: dict[str, float], ctx: Context) -> bool:
        """Whether the output stands still after reversals and never runs back (see below).

        After a reversal and an input travel s, stops of half-widths rᵢ and weights Wᵢ (in
        the lagging sign) leave the output |Δy(s)| = K·s − Σ Wᵢ·min(s, 2rᵢ), K the ratio.
        Play: the slope K − ΣWᵢ at least halves right after the reversal, and Δy never
        goes below zero by more than MAX_BACKWARDS of the lost motion Σ Wᵢ·2rᵢ / K.
        """
        return standstill_ok(coef, ctx, self.name)

    def forms(self, ctx: Context) -> list[Form]:
        prob, effect = ctx.prob, self.name
        sig = self._signal(ctx)
        orient = 1.0 if prob.nominal_kind == "swab" else ctx.orient
        lo, hi = (-np.inf, 0.0) if orient >= 0 else (0.0, np.inf)
        span = (float(np.ptp(sig)) or 1.0) if prob.nominal_kind == "swab" else ctx.x_range
        floor = 0.0 if prob.nominal_kind == "swab" else NOISE_RADII * motion_noise(prob)
        return [("play operator (backlash)", lambda r: form(
            effect, "play", [prob.per_file(lambda s: play_bank(s, np.array([r]))[:, 0], sig)],
            ["w_play"], [lo], [hi], half_width=r), max(0.002 * span, floor), 0.15 * span)]

    def finish(self, params: dict[str, float], ctx: Context) -> dict[str, float]:
        k = params.get("nominal.spring", params.get("nominal.gain", 1.0))
        r = params.get("half_width", 0.0)
        # 1: the output stood still over the whole take-up travel 2r; less: it crept on
        # at a reduced slope (a compliant take-up). The play width is the lost motion: the
        # input travel between the two branches of the loop, 2r times that share.
        share = min(-params.get("w_play", 0.0) / k, 1.0) if k else 1.0
        params["standstill_share"] = share
        params["take_up_travel"] = 2.0 * r
        params["play_width"] = 2.0 * r * share
        return params

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        width = params.get("play_width", 0.0)
        travel = params.get("take_up_travel", width)
        k = params.get("nominal.spring", params.get("nominal.gain", 0.0))
        moved = standstill(prob, k, 0.8 * travel) if prob.nominal_kind != "swab" else None
        if prob.nominal_kind != "swab" and "nominal.spring" in params:
            # Against the branches' own slope: the nominal's ratio, fitted through the loop,
            # tilts each branch and turns position into an apparent speed dependence.
            r0 = prob.y - params["nominal.spring"] * prob.x - params.get("nominal.offset", 0.0)
        sw = width_by_speed(prob, r0, settle=travel)
        txt = (f"after every reversal of {prob.motion} the output lags the input by a lost "
               f"motion of {g3(width)} (play width), taken up over {g3(travel)} of travel")
        if moved is not None:
            txt += (f", moving {100 * moved:.0f} % of what the ratio {g3(k)} would give "
                    f"over it")
        if sw is not None:
            how = ("it does not grow with speed, where a lag's error would"
                   if sw.rate_independent else "it grows with speed")
            txt += (f"; the loop's half-width is {g3(sw.slow)} at the slowest and "
                    f"{g3(sw.fast)} at the fastest third of the speeds ({sw.speed_ratio:.1f}× "
                    f"faster): {how}")
        return txt

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        return (d.prob.motion, d.prob.x,
                "residual against the input (colour: sign of velocity): a parallelogram", True)


EFFECT = Backlash()
