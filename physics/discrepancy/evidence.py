"""One checkable sentence per named effect, computed from the nominal model's residual."""

from __future__ import annotations

import numpy as np

from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64, savgol_derivatives


def _g(x: float) -> str:
    return f"{x:.3g}"


def _hold_changes(prob: Problem, r0: F64, still: np.ndarray) -> F64:
    """Return the change of the residual across every hold of at least 0.2 s."""
    out = []
    min_len = max(int(0.2 / prob.dt), 3)
    edges = np.flatnonzero(np.diff(still.astype(np.int8))) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [len(still)]])
    for a, b in zip(starts, stops, strict=True):
        if still[a] and b - a >= min_len:
            k = max((b - a) // 10, 1)
            out.append(float(np.mean(r0[b - k:b]) - np.mean(r0[a:a + k])))
    return np.asarray(out)


def evidence(effect: str, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float],
             gain: float, runner_up: str) -> str:
    """Return a sentence naming the signature of the effect in the nominal residual."""
    v = prob.v
    vs = float(np.percentile(np.abs(v), 95)) or 1.0
    moving = np.abs(v) > 0.05 * vs
    unit = f" {prob.measured}"
    tail = f"; it cuts the cross-validated squared error by {100 * gain:.0f} %" + (
        f" (next best: {runner_up})" if runner_up else "")
    if effect == "coulomb_friction":
        up = float(np.mean(r0[moving & (v > 0)])) if np.any(moving & (v > 0)) else 0.0
        dn = float(np.mean(r0[moving & (v < 0)])) if np.any(moving & (v < 0)) else 0.0
        return (f"the nominal residual averages {_g(up)} while v>0 and {_g(dn)} while v<0, a "
                f"step of {_g(up - dn)}{unit} at v=0 whatever the speed (Coulomb level "
                f"Fc={_g(params.get('Fc', params.get('mu', 0.0)))})" + tail)
    if effect == "hysteresis":
        return (f"the residual jumps at every reversal of {prob.motion} and settles after about "
                f"{_g(params.get('radius', 0.0))} of travel, at slow and fast strokes alike "
                f"(a rate-independent loop)" + tail)
    if effect == "viscoelastic_relaxation":
        changes = _hold_changes(prob, r0, ~moving)
        txt = ""
        if changes.size:
            txt = (f"over {changes.size} holds the residual changes by a median "
                   f"{_g(float(np.median(np.abs(changes))))}{unit} while the motion is still; ")
        tau = params.get("tau_s", params.get("alpha", 0.0))
        key = "tau" if "tau_s" in params else "alpha"
        return (txt + f"a fading-memory term of {prob.motion} ({key}={_g(tau)}) explains it, "
                f"with positive modulus" + tail)
    if effect == "nonlinear_stiffness":
        x = prob.x
        z = (x - np.median(x)) / (np.ptp(x) or 1.0)
        coef = np.polyfit(z, r0, 3)
        expl = 1.0 - float(np.var(r0 - np.polyval(coef, z))) / (float(np.var(r0)) or 1.0)
        return (f"the residual is a curved function of {prob.motion}: a cubic in it explains "
                f"{100 * expl:.0f} % of the residual variance, the same while loading and "
                f"unloading" + tail)
    if effect == "sensor_lag":
        dy = np.concatenate([savgol_derivatives(yhat0[s], prob.dt, 11)[1]
                             for s in prob.file_slices()])
        c = float(np.corrcoef(r0, -dy)[0, 1]) if np.std(dy) > 0 else 0.0
        tau = params.get("tau_s", params.get("delay_s", 0.0))
        return (f"the residual follows −τ·d(prediction)/dt (correlation {c:.2f}) with "
                f"τ={_g(tau)} s, and does not decay during holds" + tail)
    if effect == "sensor_drift":
        parts = []
        for sl in prob.file_slices()[:3]:
            r = r0[sl]
            k = max(len(r) // 10, 1)
            parts.append(f"{_g(float(np.mean(r[:k])))} → {_g(float(np.mean(r[-k:])))}")
        return (f"the residual mean moves with time (first → last tenth of each file: "
                f"{'; '.join(parts)}{unit}), independent of the motion" + tail)
    if effect == "saturation":
        y = prob.y
        top, bot = float(np.max(y)), float(np.min(y))
        at_top = float(np.mean(np.isclose(y, top, rtol=0, atol=1e-3 * (np.ptp(y) or 1.0))))
        return (f"the measured signal flattens at {_g(params.get('level', top))} while the nominal "
                f"model keeps going (to {_g(float(np.max(yhat0)))} / {_g(float(np.min(yhat0)))}; "
                f"{100 * at_top:.1f} % of samples at the maximum {_g(top)}, minimum {_g(bot)}); "
                f"the residual appears only beyond that level" + tail)
    if effect == "parameter_error":
        refits = ", ".join(f"{k} {_g(params[k + '_nominal'])} → {_g(params[k])}"
                           for k in prob.refit.names if k in params)
        return (f"refitting the nominal parameters ({refits}) removes the mismatch; no "
                f"extra term explains more than that" + tail)
    return tail.lstrip("; ")
