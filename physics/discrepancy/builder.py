"""Build a lumped problem with each recording's own derivative estimate.

Each recording gets its own Savitzky–Golay window, and may get the state-variable
prefilter instead (``prefiltered``): the same low-pass on its force and on every term of
the equation, derivatives taken exactly in the frequency domain (Young; Garnier & Wang).
A problem may mix the two: a prefiltered recording's effect columns go through its
filter (``Problem.prepare``), a smoothed one's are used as they are.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from physics.discrepancy.problem import I64, Problem, Recording, Terms
from physics.discrepancy.signals import F64, savgol_derivatives, spectral_filter

LUMPED_TERMS = ("mass", "damper", "spring", "offset")


@dataclass(frozen=True)
class LumpedSpec:
    """Which lumped terms the nominal model has, and which of them have fixed values."""

    terms: tuple[str, ...]
    values: dict[str, float]

    @property
    def free(self) -> tuple[str, ...]:
        return tuple(t for t in self.terms if t not in self.values)


def _term(name: str, x: F64, v: F64, a: F64) -> F64:
    return {"mass": a, "damper": v, "spring": x, "offset": np.ones_like(x)}[name]


def _stack(cols: list[F64], n: int) -> F64:
    return np.column_stack(cols) if cols else np.zeros((n, 0))


@dataclass
class LumpedBuilder:
    """Everything a lumped problem is made of, before the derivatives are chosen."""

    recs: list[Recording]
    spec: LumpedSpec
    inputs: tuple[str, ...]
    known: list[F64]
    dt: float
    blocks: tuple[I64, I64, I64, I64]  # block, holdout, train, fold
    measured: str
    motion: str

    @property
    def y(self) -> F64:
        return np.concatenate([r.y for r in self.recs])

    def _motions(self) -> list[F64]:
        return [r.x for r in self.recs if r.x is not None]

    def _problem(self, x: F64, v: F64, a: F64) -> Problem:
        recs, spec = self.recs, self.spec
        y = self.y
        file_id = np.concatenate([np.full(len(r.y), i)
                                  for i, r in enumerate(recs)]).astype(np.int64)
        t = np.concatenate([r.t - r.t[0] for r in recs])
        free_names = list(spec.free) + [f"input:{n}" for n in self.inputs]
        free_cols = [_term(n, x, v, a) for n in spec.free] + list(self.known)
        refit_names = [n for n in spec.terms if n in spec.values]
        refit_cols = [_term(n, x, v, a) for n in refit_names]
        base = np.zeros_like(y)
        for n in refit_names:
            base = base + spec.values[n] * _term(n, x, v, a)
        block, hold, train, fold = (b.copy() for b in self.blocks)
        prob = Problem(
            files=[r.name for r in recs], file_id=file_id, t=t, dt=self.dt, y=y, base=base,
            free=Terms(free_names, _stack(free_cols, len(y))),
            refit=Terms(refit_names, _stack(refit_cols, len(y)),
                        {n: spec.values[n] for n in refit_names}),
            x=x, v=v, a=a, normal=None, phase=None, block=block, holdout_blocks=hold,
            train_blocks=train, fold=fold, measured=self.measured, motion=self.motion,
            nominal_kind="lumped")
        prob.pin_event_blocks(np.concatenate(self._motions()))
        return prob

    def savgol(self, windows: list[int]) -> Problem:
        """Return the problem with smoothed derivatives, one window per recording."""
        parts = [savgol_derivatives(x, self.dt, w)
                 for x, w in zip(self._motions(), windows, strict=True)]
        x, v, a = (np.concatenate([p[i] for p in parts]) for i in range(3))
        prob = self._problem(x, v, a)
        prob.window = max(windows)
        prob.windows = list(windows)
        return prob

    def prefiltered(self, cutoffs: list[float | None], windows: list[int]) -> Problem:
        """Return the problem with the prefilter on the recordings that have a cutoff.

        The effect banks see such a recording's motion through a wider low-pass (3× the
        cutoff): their columns are nonlinear in it and are filtered after they are formed,
        the way the force was; the same filter on x first would drop the harmonics a
        nonlinearity makes. Recordings without a cutoff keep their smoothed derivatives.
        """
        prob = self.savgol(windows)
        dt = self.dt
        sl = prob.file_slices()
        y = self.y
        xs = self._motions()
        eq = [list(savgol_derivatives(x, dt, w)) for x, w in zip(xs, windows, strict=True)]
        wide = [list(savgol_derivatives(x, dt, w)) for x, w in zip(xs, windows, strict=True)]
        filters: list[Callable[[F64], F64] | None] = []
        weight = np.ones(len(y))
        for i, (x, c) in enumerate(zip(xs, cutoffs, strict=True)):
            if c is None:
                filters.append(None)
                continue
            band = min(3.0 * c, 0.45 / dt)
            wide[i] = [spectral_filter(x, dt, band, k) for k in range(3)]
            eq[i] = [spectral_filter(x, dt, c, k) for k in range(3)]
            filters.append(partial(spectral_filter, dt=dt, cutoff=c))
            edge = int(min(np.ceil(2.0 / (c * dt)), (sl[i].stop - sl[i].start) // 10))
            weight[sl[i].start:sl[i].start + edge] = 0.0
            weight[sl[i].stop - edge:sl[i].stop] = 0.0
        prob.x, prob.v, prob.a = (np.concatenate([w[k] for w in wide]) for k in range(3))
        x, v, a = (np.concatenate([e[k] for e in eq]) for k in range(3))
        known = [np.concatenate([f(k[s]) if f is not None else k[s]
                                 for f, s in zip(filters, sl, strict=True)])
                 for k in self.known]
        free_cols = [_term(n, x, v, a) for n in self.spec.free] + known
        refit_cols = [_term(n, x, v, a) for n in prob.refit.names]
        base = np.zeros_like(y)
        for n in prob.refit.names:
            base = base + self.spec.values[n] * _term(n, x, v, a)
        w = weight[:, None]
        prob.free = Terms(prob.free.names, _stack(free_cols, len(y)) * w)
        prob.refit = Terms(prob.refit.names, _stack(refit_cols, len(y)) * w, prob.refit.values)
        prob.y = np.concatenate([f(y[s]) if f is not None else y[s]
                                 for f, s in zip(filters, sl, strict=True)]) * weight
        prob.base = base * weight
        prob.colfilters, prob.weight = filters, weight
        return prob
