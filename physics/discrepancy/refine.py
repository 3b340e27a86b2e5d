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

import numpy as np
from scipy.optimize import minimize_scalar

from physics.discrepancy.effects import EFFECTS, Context, Variant, prepared
from physics.discrepancy.fitting import Fit, fit_design
from physics.discrepancy.problem import Problem
from physics.discrepancy.select import assemble
from physics.discrepancy.signals import F64

Maker = Callable[[float], Variant]


@dataclass
class Compact:
    """The compact model of one effect and the fit it belongs to."""

    effect: str
    model: str
    variant: Variant
    fit: Fit
    parameters: dict[str, float]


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


def rebuild(prob: Problem, ctx: Context, effect: str, recipe: dict[str, float | str]
            ) -> Variant:
    """Return the compact variant a recipe names, made anew on a problem (diagnose apply)."""
    forms = {m: (maker, lo) for m, maker, lo, _ in EFFECTS[effect].forms(ctx)}
    name = str(recipe["form"])
    if name not in forms:
        raise KeyError(f"{effect}: no compact form {name!r} on this recording "
                       f"(forms: {sorted(forms)})")
    maker, lo = forms[name]
    p = float(recipe["p"])
    var = maker if isinstance(maker, Variant) else maker(float(round(p)) if lo < 0 else p)
    key = str(recipe.get("gate", ""))
    if key:
        value = float(recipe["gate_value"])
        late = np.zeros(prob.n)
        for sl in prob.file_slices():
            late[sl] = prob.t[sl] >= value * prob.t[sl][-1]
        mask = {"active_from_fraction_of_T": late, "active_until_fraction_of_T": 1.0 - late,
                "active_above_x": (prob.x > value).astype(float),
                "active_below_x": (prob.x < value).astype(float)}[key]
        var = _masked(var, key, value, mask)
    out = prepared([var], prob)[0]
    out.recipe = dict(recipe)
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
    for model, maker, lo, hi in EFFECTS[effect].forms(ctx):
        for text, key, value, mask in masks:
            name = f"{model}, {text}" if text else model

            def make(p: float, maker: Maker | Variant = maker, key: str = key,
                     value: float = value, mask: F64 = mask, model: str = model) -> Variant:
                var = maker if isinstance(maker, Variant) else maker(p)
                var = _masked(var, key, value, mask) if key else var
                out = prepared([var], prob)[0]
                out.recipe = {"form": model, "p": float(p), "gate": key, "gate_value": value}
                return out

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
    params = EFFECTS[effect].finish(params, ctx)
    return Compact(effect=effect, model=model, variant=var, fit=fit, parameters=params)
