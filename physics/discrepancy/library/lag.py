"""Sensor dynamics: the whole prediction through a first-order lag or a pure delay."""

from __future__ import annotations

from functools import partial

import numpy as np
from scipy.signal import savgol_filter

from physics.discrepancy.library.base import Context, Diagnosed, Effect, Form, Variant, g3
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64, delay, lowpass, savgol_derivatives

#: The longest lag or delay a force sensor and its amplifier may have, s. Sensors respond
#: in milliseconds; a "lag" of seconds on a quasi-static test is a material memory (or a
#: wrong model), never a sensor, so it is not offered.
MAX_SENSOR_LAG_S = 0.5
#: The least correlation of the residual with −dF/dt for a lag to be offered (true lags in
#: the suites: 0.4–0.97; null cases: |r| < 0.01).
MIN_CORR = 0.1


class Lag(Effect):
    """A lagged or delayed sensor: residual ≈ −τ·dF/dt, no decay during holds."""

    name = "sensor_lag"
    order = 4
    static = True
    gateable = False
    scored_on_lag_window = True
    rate = "dependent"
    signature = "a fast step with a reference sensor (the lag shows as a delay)"

    def bank(self, ctx: Context) -> list[Variant]:
        dt = ctx.prob.dt
        empty = np.zeros((ctx.prob.n, 0))
        out = []
        # Dense grids: a mis-set delay leaves an error ∝ dF/dt, which the choice of
        # derivative window (see Problem.alt) then tries to hide.
        for k in (1, 2, 3, 4, 6, 8, 11, 16, 22, 32, 45, 64):
            tau = k * dt
            if tau > MAX_SENSOR_LAG_S:
                break
            out.append(Variant(self.name, f"first-order lag {tau:.3g} s", empty, np.zeros(0),
                               np.zeros(0), [], transform=partial(lowpass, tau=tau, dt=dt),
                               params={"tau_s": tau}))
        for d in (1, 2, 3, 4, 6, 8, 11, 16, 22, 32, 45):
            if d * dt > MAX_SENSOR_LAG_S:
                break
            out.append(Variant(self.name, f"delay {d * dt:.3g} s", empty, np.zeros(0),
                               np.zeros(0), [], transform=partial(delay, samples=d),
                               params={"delay_s": d * dt}))
        return out

    def admits(self, ctx: Context) -> bool:
        """Whether the current residual follows −dF/dt at all (corr ≥ MIN_CORR).

        A lag or delay of the sensor leaves a residual ≈ −τ·dF/dt; without that, a short
        lowpass of the prediction only averages the noise the derivative estimate put into
        it, which cross-validation rewards a little (seen on a null sweep at 1 kHz).
        """
        prob = ctx.prob
        r = prob.y - ctx.prediction
        dy = prob.per_file(lambda s: savgol_filter(s, min(11, len(s) - 1 + len(s) % 2), 3,
                                                   deriv=1, delta=prob.dt, mode="interp"),
                           ctx.prediction)
        if np.std(dy) <= 0 or np.std(r) <= 0:
            return False
        return float(np.corrcoef(r, -dy)[0, 1]) >= MIN_CORR

    def forms(self, ctx: Context) -> list[Form]:
        prob, dt, effect = ctx.prob, ctx.prob.dt, self.name
        empty = np.zeros((prob.n, 0))

        def lag(tau: float) -> Variant:
            return Variant(effect, "lag", empty, np.zeros(0), np.zeros(0), [],
                           transform=lambda s: lowpass(s, tau, dt), params={"tau_s": tau})

        def dly(k: int) -> Variant:
            return Variant(effect, "delay", empty, np.zeros(0), np.zeros(0), [],
                           transform=lambda s: delay(s, k), params={"delay_s": k * dt})

        forms: list[Form] = []
        if 0.5 * dt < MAX_SENSOR_LAG_S:
            forms.append(("first-order lag", lag, 0.5 * dt, min(200 * dt, MAX_SENSOR_LAG_S)))
        if 2 * dt <= MAX_SENSOR_LAG_S:
            forms.append(("pure delay", lambda k: dly(round(k)), -1.0,
                          float(min(100, int(MAX_SENSOR_LAG_S / dt)))))
        return forms

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        dy = np.concatenate([savgol_derivatives(yhat0[s], prob.dt, 11)[1]
                             for s in prob.file_slices()])
        c = float(np.corrcoef(r0, -dy)[0, 1]) if np.std(dy) > 0 else 0.0
        tau = params.get("tau_s", params.get("delay_s", 0.0))
        return (f"the residual follows −τ·d(prediction)/dt (correlation {c:.2f}) with "
                f"τ={g3(tau)} s, and does not decay during holds")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        yhat = d.selection.nominal.prediction
        dy = np.concatenate([savgol_derivatives(yhat[s], d.prob.dt, 11)[1]
                             for s in d.prob.file_slices()])
        return "−d(nominal)/dt", -dy, "residual against −dF/dt: a lag is a straight line", False


EFFECT = Lag()
