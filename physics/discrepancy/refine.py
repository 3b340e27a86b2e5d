"""Compact physical models of the named effects, with their parameters fitted.

The banks say *which* effect; here each is replaced by a model a person would write down
— Coulomb + viscous or Stribeck friction, a Zener element or a power law, a Jenkins
(stop-operator) hysteresis element, a cubic or Hertz-type stiffness, a first-order lag or
a delay, a linear or exponential drift, a clip — with its nonlinear parameter tuned on the
training blocks. Among an effect's forms the simplest one within 1 % of the best
cross-validated error is kept.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy.optimize import minimize_scalar

from physics.discrepancy.effects import FLAT, MAX_SENSOR_LAG_S, Context, Variant, prepared
from physics.discrepancy.fitting import Fit, fit_design
from physics.discrepancy.problem import Problem
from physics.discrepancy.select import assemble
from physics.discrepancy.signals import (
    F64,
    delay,
    lowpass,
    play_bank,
    powerlaw_state,
    relaxation_state,
)

Maker = Callable[[float], Variant]


@dataclass
class Compact:
    """The compact model of one effect and the fit it belongs to."""

    effect: str
    model: str
    variant: Variant
    fit: Fit
    parameters: dict[str, float]


def _var(effect: str, label: str, cols: list[F64], names: list[str], lb: list[float],
         ub: list[float], **params: float) -> Variant:
    return Variant(effect=effect, label=label, cols=np.column_stack(cols), lb=np.array(lb),
                   ub=np.array(ub), names=names, params=dict(params))


def _tune(prob: Problem, prior: list[Variant], make: Maker, lo: float, hi: float,
          refit: bool) -> tuple[Variant, Fit]:
    """Tune one positive nonlinear parameter on a log scale by training error."""
    def sse(logp: float) -> float:
        fit = fit_design(prob, assemble(prob, [*prior, make(float(np.exp(logp)))], refit=refit))
        r = (prob.y - fit.prediction)[~prob.holdout_mask]
        return float(r @ r)

    grid = np.linspace(np.log(lo), np.log(hi), 7)
    k = int(np.argmin([sse(g) for g in grid]))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    res = minimize_scalar(sse, bounds=(a, b), method="bounded", options={"xatol": 0.02})
    var = make(float(np.exp(res.x)))
    return var, fit_design(prob, assemble(prob, [*prior, var], refit=refit))


def _tune_int(prob: Problem, prior: list[Variant], make: Maker, hi: int,
              refit: bool) -> tuple[Variant, Fit]:
    """Tune a whole-number parameter: a coarse geometric scan, then every integer near the best."""
    seen: dict[int, Fit] = {}

    def fit_at(k: int) -> Fit:
        if k not in seen:
            seen[k] = fit_design(prob, assemble(prob, [*prior, make(float(k))], refit=refit))
        return seen[k]

    coarse = sorted({int(k) for k in np.geomspace(1, hi, 12).round()})
    scores = [fit_at(k).cv_total for k in coarse]
    i = int(np.argmin(scores))
    lo_k = coarse[max(i - 1, 0)]
    hi_k = coarse[min(i + 1, len(coarse) - 1)]
    for k in range(lo_k, hi_k + 1):
        fit_at(k)
    best = min(seen, key=lambda k: seen[k].cv_total)
    return make(float(best)), seen[best]


def _forms(effect: str, ctx: Context) -> list[tuple[str, Maker | Variant, float, float]]:
    """Return the compact forms of an effect: (model name, maker or fixed variant, range)."""
    prob, o = ctx.prob, ctx.orient
    pos, neg = (0.0, np.inf) if o >= 0 else (-np.inf, 0.0)
    v, x, dt, vs, xr = prob.v, prob.x, prob.dt, ctx.v_scale, ctx.x_range
    free = [-np.inf]
    inf = [np.inf]
    if effect == "coulomb_friction":
        sgn = np.tanh(v / (1e-3 * vs))
        extra = "damper" not in prob.free.names + prob.refit.names
        vcols, vn, vl, vu = ([v], ["Fv"], free, inf) if extra else ([], [], [], [])
        forms: list[tuple[str, Maker | Variant, float, float]] = [
            ("Coulomb + viscous", _var(effect, "coulomb", [sgn, *vcols], ["Fc", *vn],
                                       [pos, *vl], [neg, *vu]), 0, 0),
            ("Stribeck", lambda s: _var(effect, "stribeck", [sgn, np.exp(-(v / s) ** 2) * sgn,
                                        *vcols], ["Fc", "Fs-Fc", *vn], [pos, pos, *vl],
                                        [neg, neg, *vu], vs_m_per_s=s), 0.01 * vs, 0.5 * vs),
            ("tanh-smoothed Coulomb", lambda s: _var(effect, "tanh", [np.tanh(v / s), *vcols],
                                                     ["Fc", *vn], [pos, *vl], [neg, *vu],
                                                     v_smooth=s), 1e-3 * vs, 0.2 * vs),
            ("Dahl (Coulomb with presliding stiffness)", lambda r: _var(
                effect, "dahl", [prob.per_file(lambda s: play_bank(s, np.array([r]))[:, 0], x) / r,
                                 *vcols], ["Fc", *vn], [pos, *vl], [neg, *vu],
                presliding_m=r), 1e-4 * xr, 1e-2 * xr)]
        if prob.normal is not None:
            fn = prob.normal
            forms.append(("Coulomb, load-dependent (mu*Fn)",
                          _var(effect, "mu", [sgn * fn, *vcols], ["mu", *vn], [pos, *vl],
                               [neg, *vu]), 0, 0))
        return forms
    if effect == "hysteresis":
        forms = [("Jenkins element (stop operator)", lambda r: _var(
            effect, "stop", [prob.per_file(lambda s: play_bank(s, np.array([r]))[:, 0], x)],
            ["k_h"], [pos], [neg], radius=r), 0.01 * xr, 0.5 * xr)]
        if prob.nominal_kind == "swab":
            yh = ctx.prediction
            yr = float(np.ptp(yh)) or 1.0
            forms.append(("sensor play operator on the predicted signal", lambda r: _var(
                effect, "stopF",
                [prob.per_file(lambda s: play_bank(s, np.array([r]))[:, 0], yh) / r],
                ["half_loop"], [0.0], [np.inf], radius_signal=r), 0.005 * yr, 0.3 * yr))
        return forms
    if effect == "viscoelastic_relaxation":
        tmax = max(min(ctx.durations), 40 * dt)  # kernels may reach the record length
        # Less its viscous limit τ·ẋ only when a damper could otherwise be impersonated.
        visc = 1.0 if "damper" in prob.free.names + prob.refit.names else 0.0
        forms = [
            ("Zener (standard linear solid)", lambda tau: _var(
                effect, "zener",
                [prob.per_file(lambda s: relaxation_state(s, tau, dt), x) - visc * tau * v],
                ["k1"], [pos], [neg], tau_s=tau), max(5 * dt, 0.5 * prob.window * dt), tmax),
            ("power-law kernel", lambda al: _var(
                effect, "powerlaw", [prob.per_file(lambda s: powerlaw_state(s, al, 5 * dt, dt),
                                                   x)], ["k_pl"], [pos], [neg], alpha=al,
                t0_s=5 * dt), 0.05, 1.5)]
        # Prony series: one Maxwell branch per decade from the derivative filter to the
        # record length (generalised Maxwell model), positive moduli.
        t_lo = max(5 * dt, 0.5 * prob.window * dt)
        prony_taus = np.geomspace(t_lo, tmax, int(np.clip(round(3 * np.log10(tmax / t_lo)) + 1,
                                                          3, 12)))
        forms.append(("Prony series (log-spaced tau)", Variant(
            effect=effect, label="prony",
            cols=np.column_stack([prob.per_file(partial(relaxation_state, tau=float(tau), dt=dt),
                                                x) - visc * tau * v for tau in prony_taus]),
            lb=np.full(len(prony_taus), pos), ub=np.full(len(prony_taus), neg),
            names=[f"k(tau={tau:.3g})" for tau in prony_taus],
            params={f"tau{i}_s": float(tau) for i, tau in enumerate(prony_taus)}), 0, 0))
        if prob.normal is not None:
            from physics.discrepancy.effects import loaded_time

            tl, yh = loaded_time(prob), ctx.prediction
            dur = min(ctx.durations)
            forms += [
                ("creep under load, log law", lambda t0: _var(
                    effect, "creep_log", [yh * np.log10(1 + tl / t0)], ["c_log"], free, inf,
                    t0_s=t0), 5 * dt, dur),
                ("relaxation under load, exponential", lambda tau: _var(
                    effect, "creep_exp", [yh * (1 - np.exp(-tl / tau))], ["c_exp"], free, inf,
                    tau_s=tau), 5 * dt, dur)]
        return forms
    if effect == "nonlinear_stiffness":
        c, h = float(np.median(x)), xr / 2
        z = (x - c) / h
        forms = [("cubic polynomial", _var(effect, "cubic", [z**2, z**3], ["k2", "k3"],
                                           free * 2, inf * 2, x_centre=c, x_scale=h), 0, 0)]
        if float(np.min(x)) >= -0.02 * xr:
            forms.append(("power law k*x^n", lambda n: _var(
                effect, "power", [(np.maximum(x, 0) / h) ** n], ["k_n"], free, inf, n=n,
                x_scale=h), 1.05, 4.0))
        return forms
    if effect == "sensor_lag":
        empty = np.zeros((prob.n, 0))

        def lag(tau: float) -> Variant:
            return Variant(effect, "lag", empty, np.zeros(0), np.zeros(0), [],
                           transform=lambda s: lowpass(s, tau, dt), params={"tau_s": tau})

        def dly(k: int) -> Variant:
            return Variant(effect, "delay", empty, np.zeros(0), np.zeros(0), [],
                           transform=lambda s: delay(s, k), params={"delay_s": k * dt})
        forms_lag: list[tuple[str, Maker | Variant, float, float]] = []
        if 0.5 * dt < MAX_SENSOR_LAG_S:
            forms_lag.append(("first-order lag", lag, 0.5 * dt, min(200 * dt, MAX_SENSOR_LAG_S)))
        if 2 * dt <= MAX_SENSOR_LAG_S:
            forms_lag.append(("pure delay", lambda k: dly(round(k)), -1.0,
                              float(min(100, int(MAX_SENSOR_LAG_S / dt)))))
        return forms_lag
    if effect == "sensor_drift":
        def trend(kind: str, T: float | None = None) -> Variant:
            cols, names = [], []
            for f, sl in enumerate(prob.file_slices()):
                t = prob.t[sl]
                for name, col in (("b1", t) if T is None else ("b_exp", 1 - np.exp(-t / T)),
                                  ("b0", np.ones_like(t))):
                    if name == "b0" and f == 0 and "offset" in prob.free.names + prob.refit.names:
                        continue
                    full = np.zeros(prob.n)
                    full[sl] = col
                    cols.append(full)
                    names.append(f"{name}[{f}]")
            q = len(cols)
            return _var(effect, kind, cols, names, free * q, inf * q, **({} if T is None
                                                                          else {"T_s": T}))
        dur = max(ctx.durations)
        gain = ctx.prediction * prob.t
        drifts: list[tuple[str, Maker | Variant, float, float]] = [
            ("linear drift b0 + b1*t", trend("linear"), 0, 0),
            ("exponential drift", lambda T: trend("exp", T), 0.02 * dur, 5 * dur)]
        if prob.nominal_kind == "lumped":
            drifts.append(("gain drift (1 + g*t)",
                           _var(effect, "gain", [gain], ["g_per_s"], free, inf), 0, 0))
        return drifts
    if effect == "saturation":
        yh = ctx.prediction
        lo_q, hi_q = np.percentile(yh, [0.5, 99.5])
        span = float(hi_q - lo_q) or 1.0
        return [
            ("clip above", lambda c: _var(effect, "clip_hi", [np.maximum(yh - (lo_q + c), 0)],
                                          ["w_hi"], [-1.0], [-FLAT], level=float(lo_q + c)),
             0.3 * span, 1.0 * span),
            ("clip below", lambda c: _var(effect, "clip_lo", [np.maximum((hi_q - c) - yh, 0)],
                                          ["w_lo"], [FLAT], [1.0], level=float(hi_q - c)),
             0.3 * span, 1.0 * span)]
    return []


def _gate_masks(prob: Problem, kind: str) -> list[tuple[str, str, float, F64]]:
    """Return candidate masks of one gate kind: (text, parameter name, level, mask)."""
    out = []
    for q in (0.3, 0.45, 0.6, 0.75):
        late = np.zeros(prob.n)
        for sl in prob.file_slices():
            late[sl] = prob.t[sl] >= q * prob.t[sl][-1]
        level = float(np.quantile(prob.x, q))
        if kind == "late":
            out.append((f"only late (t >= {q:.2f} T)", "active_from_fraction_of_T", q, late))
        elif kind == "early":
            out.append((f"only early (t < {q:.2f} T)", "active_until_fraction_of_T", q,
                        1.0 - late))
        elif kind == "high":
            out.append((f"only while x > {level:.3g}", "active_above_x", level,
                        (prob.x > level).astype(float)))
        elif kind == "low":
            out.append((f"only while x < {level:.3g}", "active_below_x", level,
                        (prob.x < level).astype(float)))
    return out


def _masked(var: Variant, key: str, value: float, mask: F64) -> Variant:
    return Variant(effect=var.effect, label=var.label, cols=var.cols * mask[:, None],
                   lb=var.lb, ub=var.ub, names=var.names, params={**var.params, key: value},
                   gate=key)


def refine(prob: Problem, effect: str, ctx: Context, prior: list[Variant],
           refit: bool, gate: str = "") -> Compact | None:
    """Fit the compact forms of one effect after the prior ones and keep the best simple one.

    With a gate (the bank was chosen confined to part of the data), every form is tuned
    under each level of that gate, so its time constant is not a compromise with the part
    of the data where the effect is absent.
    """
    results: list[tuple[str, Variant, Fit]] = []
    masks = _gate_masks(prob, gate) if gate else [("", "", 0.0, np.ones(prob.n))]
    for model, maker, lo, hi in _forms(effect, ctx):
        for text, key, value, mask in masks:
            name = f"{model}, {text}" if text else model

            def make(p: float, maker: Maker | Variant = maker, key: str = key,
                     value: float = value, mask: F64 = mask) -> Variant:
                var = maker if isinstance(maker, Variant) else maker(p)
                var = _masked(var, key, value, mask) if key else var
                return prepared([var], prob)[0]

            if isinstance(maker, Variant):
                var = make(0.0)
                fit = fit_design(prob, assemble(prob, [*prior, var], refit=refit))
            elif lo < 0:  # an integer parameter from 1 to hi
                var, fit = _tune_int(prob, prior, make, int(hi), refit)
            else:
                var, fit = _tune(prob, prior, make, lo, hi, refit)
            results.append((name.split(", only")[0] if gate else name, var, fit))
    if not results:
        return None
    per_model: dict[str, tuple[str, Variant, Fit]] = {}
    for r in results:  # best of each form, forms kept in order of simplicity
        if r[0] not in per_model or r[2].cv_total < per_model[r[0]][2].cv_total:
            per_model[r[0]] = r
    best = min(r[2].cv_total for r in per_model.values())
    model, var, fit = next(r for r in per_model.values() if r[2].cv_total <= 1.01 * best)
    if gate:
        text = next(t for t, k, v, _ in masks if k == var.gate and v == var.params.get(k))
        model = f"{model}, {text}"
    coef = fit.coef()
    params = dict(var.params)
    for name in var.names:
        params[name] = coef[f"{effect}:{name}"]
    for name in prob.free.names:
        params.setdefault(f"nominal.{name}", coef[name])
    for name in prob.refit.names:
        if f"refit:{name}" in coef:
            params[f"nominal.{name}"] = prob.refit.values[name] + coef[f"refit:{name}"]
    if effect == "coulomb_friction":
        # Friction laws are stated for the force that drives the motion (Fc > 0).
        for key in ("Fc", "Fs-Fc", "mu"):
            if key in params:
                params[key] *= ctx.orient
        if "Fs-Fc" in params:
            params["Fs"] = params["Fc"] + params.pop("Fs-Fc")
        if "nominal.damper" in params:
            params["Fv"] = ctx.orient * params["nominal.damper"]
    return Compact(effect=effect, model=model, variant=var, fit=fit, parameters=params)
