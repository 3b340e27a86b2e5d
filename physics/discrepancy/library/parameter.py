"""A nominal parameter is off: refitting the nominal values removes the mismatch."""

from __future__ import annotations

from physics.discrepancy.library.base import Effect, g3
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64


class ParameterShift(Effect):
    """Not a missing term: the nominal model is right with other parameter values.

    An effect, not an exception (``physics.params.ParameterError`` is the exception); its
    ``name`` stays ``parameter_error``, the word the reports and stored diagnoses use.
    """

    name = "parameter_error"
    order = 7
    refit = True
    signature = "a refit on a second recording (the same corrected values)"

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        refits = ", ".join(f"{k} {g3(params[k + '_nominal'])} → {g3(params[k])}"
                           for k in prob.refit.names if k in params)
        return (f"refitting the nominal parameters ({refits}) removes the mismatch; no "
                f"extra term explains more than that")


EFFECT = ParameterShift()
