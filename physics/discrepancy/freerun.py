"""Free-run (output-error) scoring: a fitted candidate run from the input alone.

Equation error scores a candidate by how well its columns fit the measured signal, in
the domain the fit was made in (for a prefiltered recording: the filtered equation). A
free run takes the weights the candidate was fitted with and runs the model on the
recorded input alone — the motion, never the measured output — in the measured signal's
own units, and scores it on the held-out blocks (Ljung, *System Identification*, ch. 7;
Schoukens & Ljung 2019). For smoothed derivatives the two agree up to the blocks they are
summed over, so there the free run is reported and may only confirm the equation error's
choice; for a prefiltered recording the free run is the unfiltered prediction, the one a
user would simulate, and it may overrule a winner within the selection margin.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from physics.discrepancy.effects import Variant
from physics.discrepancy.fitting import Design, Fit
from physics.discrepancy.problem import Problem

Assemble = Callable[..., Design]


def _raw(v: Variant) -> Variant:
    """Return the variant with its unfiltered columns."""
    if v.raw is None:
        return v
    return Variant(effect=v.effect, label=v.label, cols=v.raw, lb=v.lb, ub=v.ub, names=v.names,
                   transform=v.transform, params=dict(v.params), gate=v.gate,
                   recipe=dict(v.recipe))


def free_run(prob: Problem, fit: Fit, chosen: list[Variant], var: Variant | None,
             refit: bool, assemble: Assemble) -> float:
    """Return the held-out RMSE of a fitted model run on the input alone.

    ``assemble`` builds a design from variants (``select.assemble``), passed in so that
    this module needs nothing of the selection.
    """
    if prob.raw is None:
        pred, y = fit.prediction, prob.y
        hold = prob.holdout_mask
    else:
        raw = prob.raw
        raw.orient = prob.orient
        extra = [] if var is None else [_raw(var)]
        design = assemble(raw, [_raw(v) for v in chosen] + extra, refit=refit)
        labels = fit.design.labels
        if design.labels != labels:
            return float("nan")
        pred = design.offset + design.A @ fit.w
        y = raw.y
        hold = raw.holdout_mask
    r = (y - pred)[hold]
    return float(np.sqrt(np.mean(r**2))) if r.size else float("nan")


def ranked_by_both(gains: dict[str, float], runs: dict[str, float], top: str,
                   margin: float) -> tuple[str, str]:
    """Return the effect the two scores put first, and which score decided.

    The equation error's winner stands unless the free run puts another candidate within
    the selection margin first; then the free run decides. Both agreeing is said so.
    """
    scored = {k: v for k, v in runs.items() if np.isfinite(v)}
    if not scored or top not in scored:
        return top, "equation error"
    best = min(scored, key=lambda k: scored[k])
    if best == top:
        return top, "equation error and free run"
    if gains[top] - gains[best] < margin and scored[best] < scored[top]:
        return best, "free run"
    return top, "equation error"
