"""Small hand-built diagnosis problems and stand-in effects for the selection's unit tests.

A problem here is a short record with a spring and an offset as nominal terms; a stand-in
effect offers one fixed column, so each candidate's cross-validated cut is known from the
data it was built with. ``only(monkeypatch, ...)`` makes the stand-ins the whole vocabulary
(the registry dict is shared by every module of the engine, so all of them see the same).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from physics.discrepancy.effects import EFFECTS, Context, Effect, Variant
from physics.discrepancy.library import Form
from physics.discrepancy.library.base import Transform
from physics.discrepancy.problem import Problem, Terms, make_blocks
from physics.discrepancy.signals import F64

N = 1200


def problem(y: F64 | None = None, *, n: int = N, refit: dict[str, float] | None = None,
            free: tuple[str, ...] = ("spring", "offset")) -> Problem:
    """Return a one-file problem: x a slow sine, nominal columns ``free`` (and ``refit``)."""
    block, hold, train, fold = make_blocks([n], 0.25)
    t = np.arange(n, dtype=np.float64) * 0.01
    x = np.sin(2 * np.pi * t / 3.0)
    v = np.gradient(x, 0.01)
    a = np.gradient(v, 0.01)
    column = {"spring": x, "damper": v, "mass": a, "offset": np.ones(n)}
    free_terms = Terms(names=list(free), matrix=np.column_stack([column[c] for c in free])
                       if free else np.zeros((n, 0)))
    refit_terms = Terms.empty(n)
    base = np.zeros(n)
    if refit:
        refit_terms = Terms(names=list(refit), matrix=np.column_stack([column[c] for c in refit]),
                            values=dict(refit))
        base = sum((value * column[c] for c, value in refit.items()), np.zeros(n))
    return Problem(files=["a"], file_id=np.zeros(n, dtype=np.int64), t=t, dt=0.01,
                   y=np.zeros(n) if y is None else y, base=base, free=free_terms,
                   refit=refit_terms, x=x, v=v, a=a, normal=None, phase=None, block=block,
                   holdout_blocks=hold, train_blocks=train, fold=fold)


def noise(n: int = N, scale: float = 0.01, seed: int = 0) -> F64:
    """Return reproducible white noise."""
    return scale * np.random.default_rng(seed).normal(size=n)


class Stub(Effect):
    """A stand-in effect whose bank is one fixed column with a non-negative weight."""

    gateable: ClassVar[bool] = False

    def __init__(self, *cols: F64, static: bool = False, implausible: tuple[int, ...] = (),
                 admits: bool = True) -> None:
        self.cols = cols
        self.calls = 0
        self.seen: list[Context] = []
        self.refined: list[Context] = []
        self.asked: list[Context | Problem] = []  # what admits, plausible, is_static saw
        self.transform: Transform | None = None
        self.told: list[tuple[Problem, F64, F64, dict[str, float]]] = []  # evidence's inputs
        self.says = ""
        self.formless = False
        self._implausible = implausible
        self._admits = admits
        self._static = static

    def bank(self, ctx: Context) -> list[Variant]:
        self.calls += 1
        self.seen.append(ctx)
        return self._variants()

    def _variants(self) -> list[Variant]:
        if self.transform is not None:
            return [Variant(effect=self.name, label=f"{self.name} transform",
                            cols=np.zeros((len(self.cols[0]), 0)), lb=np.zeros(0),
                            ub=np.zeros(0), names=[], transform=self.transform)]
        return [Variant(effect=self.name, label=f"{self.name} column {i}", cols=c[:, None],
                        lb=np.zeros(1), ub=np.full(1, np.inf), names=[f"w{i}"], params={"i": i})
                for i, c in enumerate(self.cols)]

    def is_static(self, prob: Problem) -> bool:
        self.asked.append(prob)
        return self._static

    def admits(self, ctx: Context) -> bool:
        self.asked.append(ctx)
        return self._admits

    def plausible(self, coef: dict[str, float], ctx: Context) -> bool:
        self.asked.append(ctx)
        return not any(f"{self.name}:w{i}" in coef for i in self._implausible)

    def forms(self, ctx: Context) -> list[Form]:
        """Return one fixed compact form per column (none when ``formless``)."""
        self.refined.append(ctx)
        if self.formless:
            return []
        return [(f"{self.name} model {i}", v, 0.0, 0.0) for i, v in enumerate(self._variants())]

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        self.told.append((prob, r0, yhat0, params))
        return self.says


def stub(name: str, *cols: F64, needs_motion: bool = False, lag_window: bool = False,
         memory: str = "", static: bool = False, implausible: tuple[int, ...] = (),
         admits: bool = True, says: str = "", formless: bool = False,
         gateable: bool = False, rate: str = "", transform: Transform | None = None) -> Stub:
    """Return a stand-in effect called ``name`` offering one variant per column."""
    cls = type(f"Stub_{name}", (Stub,), {"name": name, "needs_motion": needs_motion,
                                         "scored_on_lag_window": lag_window, "memory": memory,
                                         "gateable": gateable, "rate": rate,
                                         "signature": f"{name} sign"})
    made: Stub = cls(*cols, static=static, implausible=implausible, admits=admits)
    made.says, made.formless, made.transform = says, formless, transform
    return made


def patchy() -> tuple[Problem, Stub]:
    """Return an effect that acts in two training blocks only: its resamples disagree."""
    p = problem()
    col = np.sign(p.v) * np.isin(p.block, p.train_blocks[:2])
    p.y = 2.0 * p.x + 0.5 + 0.05 * col + noise(scale=0.05)
    return p, stub("alpha", col)


def memory_look_alikes(monkeypatch: pytest.MonkeyPatch) -> Problem:
    """Return one decay from the record's start, offered as an event-anchored effect
    ("alpha") and a time-anchored look-alike ("beta"): the load events cannot tell them apart."""
    p = problem()
    decay = np.exp(-p.t / 2.0)
    p.y = 2.0 * p.x + 0.5 + 0.3 * decay + noise()
    only(monkeypatch, stub("alpha", decay, memory="event"),
         stub("beta", decay + 0.05 * p.t / p.t[-1], memory="time"))
    return p


def first_variant(effect: Effect, prob: Problem) -> Variant:
    """Return the first variant of an effect's bank on ``prob`` (before any selection)."""
    return effect.bank(Context(prob=prob, orient=1.0, prediction=np.zeros(prob.n)))[0]


class Refit(Effect):
    """The stand-in of ``parameter_error``: a refit of the nominal values, no bank."""

    name: ClassVar[str] = "parameter_error"
    refit: ClassVar[bool] = True
    gateable: ClassVar[bool] = False


def only(monkeypatch: pytest.MonkeyPatch, *effects: Effect) -> None:
    """Make ``effects`` the whole vocabulary for one test (undone by monkeypatch)."""
    for name in list(EFFECTS):
        monkeypatch.delitem(EFFECTS, name)
    for e in effects:
        monkeypatch.setitem(EFFECTS, e.name, e)
