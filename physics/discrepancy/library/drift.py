"""Slow sensor drift: a function of time alone (per-file trends, a gain drifting in time)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from physics.discrepancy.library.base import (
    Context,
    Effect,
    Form,
    Variant,
    form,
    free_bounds,
    g3,
    variant,
)
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

if TYPE_CHECKING:
    from physics.discrepancy.library.base import Diagnosed


class Drift(Effect):
    """Drift: the residual mean moves with time, whatever the load did."""

    name = "sensor_drift"
    order = 5
    gateable = False
    memory = "time"
    signature = "a long rest with no load (the reading moves anyway)"

    def bank(self, ctx: Context) -> list[Variant]:
        prob = ctx.prob
        cols, names = [], []
        for f, sl in enumerate(prob.file_slices()):
            t = prob.t[sl]
            T = max(float(t[-1]), prob.dt)
            funcs: list[tuple[str, F64]] = [("t", t / T), ("t^2", (t / T) ** 2),
                                            ("1-exp(-t/0.2T)", 1 - np.exp(-t / (0.2 * T)))]
            if f > 0 or not ctx.has_offset:
                funcs.append(("1", np.ones_like(t)))
            for name, col in funcs:
                full = np.zeros(prob.n)
                full[sl] = col
                cols.append(full)
                names.append(f"{name}[{f}]")
        if prob.nominal_kind == "lumped":
            # A gain drifting with time. Not for swab: under a steady press it is what sponge
            # relaxation and FSR creep look like, and the vocabulary names those relaxation.
            cols.append(ctx.prediction * prob.t / max(ctx.durations))
            names.append("gain*t")
        return [variant(self.name, "trend bank", cols, names, free_bounds(len(cols)))]

    def plausible(self, coef: dict[str, float], ctx: Context) -> bool:
        """Whether a drift the fit puts into unloaded samples shows there (swab: free air).

        A sensor's zero drifts whatever the load: where nothing presses on it (replayed
        normal force ≈ 0) the reading must move as the fitted drift says. An FSR clips at
        zero, so only a drift upwards can show; a loop or a relaxation of the load reads
        zero there. Lumped recordings have no unloaded state to check.
        """
        prob = ctx.prob
        if prob.nominal_kind != "swab" or prob.normal is None:
            return True
        noise = float(np.median(np.abs(np.diff(prob.y - ctx.prediction)))) / 0.6745
        # Unloaded and settled: no replayed force, and a prediction within the noise.
        free = (prob.normal <= 1e-3 * (float(np.max(prob.normal)) or 1.0)) \
            & (np.abs(ctx.prediction) <= 2.0 * noise)
        if np.count_nonzero(free) < 20:
            return True
        bank = self.bank(ctx)[0]
        w = np.array([coef.get(f"{self.name}:{n}", 0.0) for n in bank.names])
        expected = np.maximum(bank.cols[free] @ w, 0.0)
        size = float(np.mean(expected))
        if size < 3.0 * noise:
            return True
        seen = float(np.mean(np.maximum((prob.y - ctx.prediction)[free], 0.0)))
        return seen >= 0.3 * size

    def forms(self, ctx: Context) -> list[Form]:
        prob, effect = ctx.prob, self.name

        def trend(kind: str, T: float | None = None) -> Variant:
            cols, names = [], []
            for f, sl in enumerate(prob.file_slices()):
                t = prob.t[sl]
                for name, col in (("b1", t) if T is None else ("b_exp", 1 - np.exp(-t / T)),
                                  ("b0", np.ones_like(t))):
                    if name == "b0" and f == 0 and ctx.has_offset:
                        continue
                    full = np.zeros(prob.n)
                    full[sl] = col
                    cols.append(full)
                    names.append(f"{name}[{f}]")
            q = len(cols)
            return form(effect, kind, cols, names, [-np.inf] * q, [np.inf] * q,
                        **({} if T is None else {"T_s": T}))

        dur = max(ctx.durations)
        forms: list[Form] = [
            ("linear drift b0 + b1*t", trend("linear"), 0, 0),
            # Time constants inside the record only: a longer one is the linear drift.
            ("exponential drift", lambda T: trend("exp", T), 0.02 * dur, dur)]
        if prob.nominal_kind == "lumped":
            forms.append(("gain drift (1 + g*t)", form(
                effect, "gain", [ctx.prediction * prob.t], ["g_per_s"], [-np.inf], [np.inf]),
                0, 0))
        return forms

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        parts = []
        for sl in prob.file_slices()[:3]:
            r = r0[sl]
            k = max(len(r) // 10, 1)
            parts.append(f"{g3(float(np.mean(r[:k])))} → {g3(float(np.mean(r[-k:])))}")
        return (f"the residual mean moves with time (first → last tenth of each file: "
                f"{'; '.join(parts)} {prob.measured}), independent of the motion")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        return "time in file, s", d.prob.t, "residual against time: a trend", False


EFFECT = Drift()
