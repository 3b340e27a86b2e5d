"""One checkable sentence per named effect, computed from the nominal model's residual.

The sentence itself comes from the effect object (``physics.discrepancy.library``); this
adds what every sentence ends with: the cut of the cross-validated error and the runner-up.
"""

from __future__ import annotations

from physics.discrepancy.library import EFFECTS
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64


def evidence(effect: str, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float],
             gain: float, runner_up: str) -> str:
    """Return a sentence naming the signature of the effect in the nominal residual."""
    tail = f"; it cuts the cross-validated squared error by {100 * gain:.0f} %" + (
        f" (next best: {runner_up})" if runner_up else "")
    head = EFFECTS[effect].evidence(prob, r0, yhat0, params) if effect in EFFECTS else ""
    return head + tail if head else tail.lstrip("; ")
