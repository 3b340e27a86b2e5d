"""The candidate library as the engine uses it: variants, gates and the vocabulary.

Every effect is one object in ``physics.discrepancy.library`` (its bank, compact forms,
bounds, plausibility check, evidence and figure). Each bank is made linear in its weights
with fixed grids of memory operators, so one least-squares solve scores it; the nonlinear
parameters (time constants, radii, velocity scales) live on the grids. Bounds keep every
bank physical — friction and hysteresis dissipate energy, relaxation moduli are positive,
saturation only ever pulls the measured value back toward the clip level — which is also
what keeps the banks from imitating each other (a sensor lag looks like a *negative*
relaxation modulus). This module adds what is common to all of them: confining a bank to
part of the data (gates) and passing its columns through the problem's prefilter.
"""

from __future__ import annotations

import numpy as np

from physics.discrepancy.library import EFFECTS
from physics.discrepancy.library.base import Context, Effect, Variant
from physics.discrepancy.library.lag import MAX_SENSOR_LAG_S
from physics.discrepancy.library.relaxation import loaded_time
from physics.discrepancy.library.saturation import FLAT
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

__all__ = ["EFFECTS", "FLAT", "GATE_TEXT", "MAX_SENSOR_LAG_S", "VOCABULARY", "Context", "Effect",
           "Variant", "gated", "gates", "loaded_time", "prepared"]

#: The vocabulary, in the order candidates are reported when they tie.
VOCABULARY: tuple[str, ...] = (*EFFECTS, "none")


def gates(prob: Problem) -> dict[str, F64]:
    """Return indicator columns of parts of the data an effect may be confined to."""
    late = np.zeros(prob.n)
    for sl in prob.file_slices():
        t = prob.t[sl]
        late[sl] = t > 0.5 * t[-1]
    high = (prob.x > np.median(prob.x)).astype(float)
    return {"late": late, "early": 1.0 - late, "high": high, "low": 1.0 - high}


GATE_TEXT = {"late": "late (t > T/2)", "early": "early (t < T/2)", "high": "x above its median",
             "low": "x below its median"}


def prepared(variants: list[Variant], prob: Problem) -> list[Variant]:
    """Return variants whose columns went through the problem's prefilter (if it has one)."""
    if prob.colfilters is None:
        return variants
    return [Variant(effect=v.effect, label=v.label, cols=prob.prepare(v.cols), lb=v.lb,
                    ub=v.ub, names=v.names, transform=v.transform, params=dict(v.params),
                    gate=v.gate, recipe=dict(v.recipe), raw=v.cols) for v in variants]


def gated(variants: list[Variant], prob: Problem) -> list[Variant]:
    """Return each column variant as is and confined to each gate (if its effect allows)."""
    out = list(variants)
    for v in variants:
        if v.transform is not None or not EFFECTS[v.effect].gateable:
            continue
        for name, g in gates(prob).items():
            out.append(Variant(effect=v.effect, label=f"{v.label}, only {GATE_TEXT[name]}",
                               cols=v.cols * g[:, None], lb=v.lb, ub=v.ub,
                               names=[f"{n}|{name}" for n in v.names], params=dict(v.params),
                               gate=name))
    return out
