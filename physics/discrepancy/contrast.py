"""Effects that look alike: which fact separated two of them, and which test would.

Two facts are read off the data: where a memory is anchored (load events or time, below)
and, for a rate-independent effect against a rate-dependent one (play or friction against
a lag), whether the loop's width grows with the speed (``reversal.width_by_speed``).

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

from physics.discrepancy.events import anchor, moving, since_last
from physics.discrepancy.fitting import Fit
from physics.discrepancy.library import EFFECTS, experiment
from physics.discrepancy.problem import Problem
from physics.discrepancy.reversal import width_by_speed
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


def speed_contrast(prob: Problem, winner: str, loser: str, fit_w: Fit) -> str:
    """Return how the loop's width follows the speed, for a rate-independent and a lag.

    Measured on what the winner's own nominal terms leave (the loop against the branches'
    slope, not the nominal's tilted one), on the decelerating part of each stroke
    (``reversal.width_by_speed``).
    """
    sw = width_by_speed(prob, prob.y - _nominal_part(prob, fit_w))
    if sw is None:
        return ""
    head = (f"the loop's half-width is {sw.slow:.3g} at the slowest and {sw.fast:.3g} at the "
            f"fastest third of the speeds ({sw.speed_ratio:.1f}× faster)")
    indep = EFFECTS[winner].rate == "independent"
    if indep and sw.rate_independent:
        return f"{head}: it does not grow with speed, as {winner} and unlike {loser}"
    if not indep and not sw.rate_independent:
        return f"{head}: it grows with speed, as {winner} and unlike {loser}"
    return f"{head}: the speed does not separate {winner} from {loser} here"


def _nominal_part(prob: Problem, fit: Fit) -> F64:
    """Return the nominal terms of a fit's prediction (its effect columns left out)."""
    coef = fit.coef()
    out = prob.base.copy()
    for i, name in enumerate(prob.free.names):
        out += coef.get(name, 0.0) * prob.free.matrix[:, i]
    for i, name in enumerate(prob.refit.names):
        out += coef.get(f"refit:{name}", 0.0) * prob.refit.matrix[:, i]
    return out


def contrast_sentence(prob: Problem, winner: str, loser: str, fit_w: Fit,
                      fit_l: Fit | None) -> str:
    """Return the separating fact: memory anchoring (event / time) or rate dependence."""
    known = winner in EFFECTS and loser in EFFECTS
    kinds = (EFFECTS[winner].memory, EFFECTS[loser].memory) if known else ("", "")
    if fit_l is not None and "" not in kinds and kinds[0] != kinds[1]:
        return separation(prob, winner, loser, fit_w, fit_l, tied_winner=kinds[0] == "event")
    rates = (EFFECTS[winner].rate, EFFECTS[loser].rate) if known else ("", "")
    if "" not in rates and rates[0] != rates[1]:
        return speed_contrast(prob, winner, loser, fit_w)
    return ""


#: The load-event evidence may put a memory look-alike first when its cross-validated cut
#: is within this much of the winner's (a clear anchoring, see ``events.anchor``).
SWAP_MARGIN = 0.1


def memory_choice(prob: Problem, current: Fit, order: list[str], top: str,
                  gains: dict[str, float], min_gain: float) -> tuple[str, str, str, list[str]]:
    """Return the top effect, what decided it, the anchoring sentence and unseparated peers.

    When the winner's memory is anchored differently from a runner-up's (relaxation to
    load changes, drift to time alone), where the decay in the residual starts and
    whether it follows the load steps decide between them; when the data cannot tell
    (one load change at the record's start) and the scores are close (SWAP_MARGIN), the
    runner-up is listed beside the winner whatever the selection margin.
    """
    kind = EFFECTS[top].memory if top in EFFECTS else ""
    other = next((k for k in order if k != top and k in EFFECTS and EFFECTS[k].memory
                  and kind and EFFECTS[k].memory != kind and gains[k] >= min_gain), None)
    if other is None:
        return top, "equation error", "", []
    a = anchor(prob, prob.y - current.prediction,
               load=current.prediction if prob.nominal_kind == "swab" else None)
    if a.verdict == EFFECTS[other].memory and gains[top] - gains[other] < SWAP_MARGIN:
        return other, "load-event evidence", a.sentence, [top]
    if a.verdict == "undecided" and gains[top] - gains[other] < SWAP_MARGIN:
        return top, "equation error", a.sentence, [other]
    return top, "equation error", a.sentence, []


__all__ = ["contrast_sentence", "experiment", "load_events", "memory_choice", "separation",
           "speed_contrast"]
