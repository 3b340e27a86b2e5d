"""Effects that look alike: which fact separated two of them, and which test would.

When a runner-up explains the data within the selection margin it is reported as an
alternative with the experiment that tells the two apart (``library.experiment``: the
effect objects know their look-alikes). When one effect is tied to load
events (relaxation and creep start at a change of load or strain) and the other is a
function of time alone (drift), the evidence says where the data chose between them:
before the first load change, just after the changes, or long after them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from physics.discrepancy.events import moving, since_last
from physics.discrepancy.fitting import Fit
from physics.discrepancy.library import EFFECTS, experiment
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64


def load_events(prob: Problem) -> tuple[NDArray[np.bool_], F64]:
    """Return where a load change is under way and, per sample, the time since the last one.

    Load changes are significant moves (``events.events``: travel ≥ 2 % of the stroke, so
    noise on the motion makes none). Before the first load change of a file the time is +inf.
    """
    return moving(prob), since_last(prob)


def separation(prob: Problem, winner: str, loser: str, fit_w: Fit, fit_l: Fit,
               tied_winner: bool) -> str:
    """Return the sentence saying which fact separated an event-tied and a time-only effect."""
    moving, since = load_events(prob)
    gain = (prob.y - fit_l.prediction) ** 2 - (prob.y - fit_w.prediction) ** 2
    total = float(np.sum(np.maximum(gain, 0.0))) or 1.0
    n_events = int(np.sum(np.diff(moving.astype(np.int8)) == 1) + int(moving[0]))
    finite = since[np.isfinite(since) & ~moving]
    early = float(np.median(finite)) if finite.size else 0.0
    groups = {
        "before the first load change": ~np.isfinite(since),
        "during and just after the load changes": np.isfinite(since) & (since <= early),
        "long after the load changes": np.isfinite(since) & (since > early),
    }
    shares = {k: float(np.sum(np.maximum(gain[m], 0.0))) / total for k, m in groups.items()}
    where = max(shares, key=lambda k: shares[k])
    head = (f"{winner} beats {loser} by its fit {where} ({100 * shares[where]:.0f} % of the "
            f"difference; {n_events} load change{'s' if n_events != 1 else ''} in the data)")
    if tied_winner:
        why = {"before the first load change": "a drift would already move there, where "
                                                "the data stay flat until the load changes",
               "during and just after the load changes": "the decay restarts at every load "
                                                         "change, which a function of time "
                                                         "alone cannot follow",
               "long after the load changes": "the decay slows the way a fading memory of "
                                              "the load does, not like a trend in time"}[where]
    else:
        why = {"before the first load change": "the signal moves before any load change, "
                                                "which no memory of the load can do",
               "during and just after the load changes": "the change does not follow the "
                                                         "load steps",
               "long after the load changes": "the signal keeps moving long after the load "
                                              "stopped changing, where a memory has faded"}[where]
    return f"{head}: {why}"


def contrast_sentence(prob: Problem, winner: str, loser: str, fit_w: Fit,
                      fit_l: Fit | None) -> str:
    """Return the separating fact when one effect is event-tied and the other time-only."""
    known = winner in EFFECTS and loser in EFFECTS
    kinds = (EFFECTS[winner].memory, EFFECTS[loser].memory) if known else ("", "")
    if fit_l is None or "" in kinds or kinds[0] == kinds[1]:
        return ""
    return separation(prob, winner, loser, fit_w, fit_l, tied_winner=kinds[0] == "event")


__all__ = ["contrast_sentence", "experiment", "load_events", "separation"]
