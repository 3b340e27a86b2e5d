"""What every effect of the vocabulary is: one object owning its bank, forms and evidence.

In the spirit of pysindy's feature libraries: an :class:`Effect` holds its candidate bank
(columns linear in their weights, with bounds that keep them physical), its compact forms
(a model a person would write down, with one nonlinear parameter tuned), the check a
fitted bank must pass, its evidence sentence, the axes of its evidence figure, how its
memory is anchored (to load events or to time), and the experiments that tell it from
look-alikes. The engine (select, refine, evidence, figures, contrast) only asks these
objects; adding an effect is one new module in this package, and no code compares effect
names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np

from physics.discrepancy.fitting import Fit
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64

Transform = Callable[[F64], F64]


class Selected(Protocol):
    """What a figure reads of a selection: the nominal fit."""

    @property
    def nominal(self) -> Fit: ...


class Diagnosed(Protocol):
    """What an effect's evidence figure reads of a diagnosis (``diagnose.Diagnosis`` is one).

    A protocol here, not the class, so the vocabulary never imports the engine that uses it.
    """

    @property
    def prob(self) -> Problem: ...

    @property
    def selection(self) -> Selected: ...


@dataclass
class Variant:
    """One way of adding an effect: extra columns with bounds, or a transform of the model."""

    effect: str
    label: str
    cols: F64  # (N, q); q may be 0 for a pure transform
    lb: F64
    ub: F64
    names: list[str]
    transform: Transform | None = None  # applied per file to every column and the offset
    params: dict[str, float] = field(default_factory=dict)
    gate: str = ""  # "", "late", "early", "high", "low": the part of the data it is confined to
    #: How a compact form was made (form name, tuned parameter, gate and its level), so
    #: ``tipforce diagnose apply`` can rebuild it on a recording.
    recipe: dict[str, float | str] = field(default_factory=dict)
    #: The columns before the problem's prefilter (a free run is scored without it).
    raw: F64 | None = None


@dataclass
class Context:
    """What the banks need: the problem, the model's sign convention and current prediction."""

    prob: Problem
    orient: float  # +1 when the measured signal is the force driving the motion
    prediction: F64  # current model prediction on every sample

    @property
    def v_scale(self) -> float:
        return float(np.percentile(np.abs(self.prob.v), 95)) or 1.0

    @property
    def x_range(self) -> float:
        lo, hi = np.percentile(self.prob.x, [2, 98])
        return float(hi - lo) or 1.0

    @property
    def durations(self) -> list[float]:
        return [float(self.prob.t[s][-1]) for s in self.prob.file_slices()]

    @property
    def has_damper(self) -> bool:
        return "damper" in self.prob.free.names + self.prob.refit.names

    @property
    def has_offset(self) -> bool:
        return "offset" in self.prob.free.names + self.prob.refit.names


Maker = Callable[[float], Variant]
#: A compact form: (model name, a maker of its one tuned parameter or a fixed variant,
#: lower and upper bound of the parameter; lower < 0 means a whole number from 1 to upper).
Form = tuple[str, Maker | Variant, float, float]


def signed(q: int, orient: float) -> tuple[F64, F64]:
    """Return bounds that make q weights non-negative in the physical orientation."""
    if orient >= 0:
        return np.zeros(q), np.full(q, np.inf)
    return np.full(q, -np.inf), np.zeros(q)


def variant(effect: str, label: str, cols: list[F64], names: list[str],
            bounds: tuple[F64, F64], **params: float) -> Variant:
    """Return a column variant with array bounds."""
    return Variant(effect=effect, label=label, cols=np.column_stack(cols), lb=bounds[0],
                   ub=bounds[1], names=names, params=dict(params))


def form(effect: str, label: str, cols: list[F64], names: list[str], lb: list[float],
         ub: list[float], **params: float) -> Variant:
    """Return a compact-form variant with per-column bounds given as lists."""
    return Variant(effect=effect, label=label, cols=np.column_stack(cols), lb=np.array(lb),
                   ub=np.array(ub), names=names, params=dict(params))


def free_bounds(q: int) -> tuple[F64, F64]:
    """Return unbounded weights."""
    return np.full(q, -np.inf), np.full(q, np.inf)


def g3(x: float) -> str:
    """Format a number for evidence text."""
    return f"{x:.3g}"


class Effect:
    """One effect of the vocabulary. Subclasses override what applies to them."""

    name: ClassVar[str] = ""
    order: ClassVar[int] = 100  # place in the vocabulary (reported order on ties)
    #: The bank does not depend on the current prediction (so it is built once).
    static: ClassVar[bool] = False
    #: Column variants may be confined to part of the data (late/early, high/low x).
    gateable: ClassVar[bool] = True
    #: Also scored with the derivative window chosen as if short delays were modelled.
    scored_on_lag_window: ClassVar[bool] = False
    #: Shows only while the motion moves (a function of x or of its reversals): not offered
    #: for a lumped record that is still almost all the time (one ramp and a long hold),
    #: where its only evidence would be the ramp, which is fitted but never scored.
    needs_motion: ClassVar[bool] = False
    #: A refit of the nominal parameters instead of a bank (``parameter_error``).
    refit: ClassVar[bool] = False
    #: How the effect's memory is anchored: "event" (starts at load changes), "time"
    #: (a function of time alone) or "" (no memory).
    memory: ClassVar[str] = ""
    #: How the effect's size depends on the speed of the motion: "independent" (play,
    #: friction, hysteresis), "dependent" (a lag, whose error is τ·dF/dt) or "" (neither).
    rate: ClassVar[str] = ""
    #: What reveals the effect by itself.
    signature: ClassVar[str] = ""
    #: The experiment that tells it from a named look-alike.
    tells_apart: ClassVar[dict[str, str]] = {}

    def bank(self, ctx: Context) -> list[Variant]:
        """Return the candidate bank (columns or transforms) for the selection."""
        return []

    def is_static(self, prob: Problem) -> bool:
        """Return whether the bank can be cached for this problem."""
        return self.static

    def forms(self, ctx: Context) -> list[Form]:
        """Return the compact forms, simplest first."""
        return []

    def admits(self, ctx: Context) -> bool:
        """Return whether the data show the effect's precondition (checked before its bank)."""
        return True

    def plausible(self, coef: dict[str, float], ctx: Context) -> bool:
        """Return whether a fitted bank is physical (a symptom of a wrong model is no answer)."""
        return True

    def finish(self, params: dict[str, float], ctx: Context) -> dict[str, float]:
        """Return the compact model's parameters in the form they are reported."""
        return params

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        """Return the checkable sentence naming the signature in the nominal residual."""
        return ""

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool] | None:
        """Return the evidence plot's x-axis: label, values, title, split by branch."""
        return None
