"""Nominal models: ``lumped`` terms of a motion signal fitted by least squares, and ``swab``.

``lumped:mass,damper,spring,offset`` models the measured signal as m·ẍ + c·ẋ + k·x + b.
A term written ``name=value`` (``damper=203.5``) is a *nominal parameter*: it is held at
that value by the nominal model, and only refitted when testing ``parameter_error``.
Bare terms are always fitted. Velocity and acceleration come from a Savitzky–Golay fit
whose window is chosen by the cross-validated error of the nominal model itself, because
plain finite differences of a noisy position are mostly noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from physics.discrepancy.fitting import Design, fit_design
from physics.discrepancy.problem import DiagnosisError, Problem, Recording, Terms, make_blocks
from physics.discrepancy.signals import F64, SG_WINDOWS, delay, savgol_derivatives

LUMPED_TERMS = ("mass", "damper", "spring", "offset")


@dataclass(frozen=True)
class LumpedSpec:
    """Which lumped terms the nominal model has, and which of them have fixed values."""

    terms: tuple[str, ...]
    values: dict[str, float]

    @property
    def free(self) -> tuple[str, ...]:
        return tuple(t for t in self.terms if t not in self.values)


def parse_nominal(spec: str) -> tuple[str, LumpedSpec | None]:
    """Parse ``swab`` or ``lumped[:term[=value],...]`` into its kind and lumped terms."""
    kind, _, rest = spec.partition(":")
    kind = kind.strip()
    if kind == "swab":
        if rest:
            raise DiagnosisError("--nominal swab takes no terms; use --set to change parameters")
        return "swab", None
    if kind != "lumped":
        raise DiagnosisError(f"--nominal {spec!r}: expected 'swab' or 'lumped[:mass,damper,...]'")
    terms: list[str] = []
    values: dict[str, float] = {}
    for token in (rest or ",".join(LUMPED_TERMS)).split(","):
        name, eq, value = token.strip().partition("=")
        if not name:
            continue
        if name not in LUMPED_TERMS:
            raise DiagnosisError(
                f"--nominal lumped term {name!r} is unknown; expected some of "
                f"{', '.join(LUMPED_TERMS)} (optionally name=value)")
        terms.append(name)
        if eq:
            try:
                values[name] = float(value)
            except ValueError:
                raise DiagnosisError(
                    f"--nominal term {token!r}: {value!r} is not a number") from None
    if not terms:
        raise DiagnosisError("--nominal lumped: name at least one term, e.g. lumped:mass,damper")
    return "lumped", LumpedSpec(terms=tuple(terms), values=values)


def _term(name: str, x: F64, v: F64, a: F64) -> F64:
    return {"mass": a, "damper": v, "spring": x, "offset": np.ones_like(x)}[name]


def lumped_problem(recs: list[Recording], spec: LumpedSpec, *, holdout: float,
                   inputs: tuple[str, ...] = (), measured: str = "y",
                   motion: str = "x") -> Problem:
    """Stack recordings into a lumped-model problem, choosing the derivative window."""
    for r in recs:
        if r.x is None:
            raise DiagnosisError(f"{r.name}: the lumped nominal needs a motion column (--motion)")
        if len(r.y) < 50:
            raise DiagnosisError(f"{r.name}: only {len(r.y)} samples; need at least 50")
    dts = [float(np.median(np.diff(r.t))) for r in recs]
    dt = float(np.median(dts))
    if any(abs(d - dt) > 0.05 * dt for d in dts):
        raise DiagnosisError(f"recordings have different sample rates ({dts}); resample first")
    block, hold, train, fold = make_blocks([len(r.y) for r in recs], holdout)
    file_id = np.concatenate([np.full(len(r.y), i) for i, r in enumerate(recs)]).astype(np.int64)
    y = np.concatenate([r.y for r in recs])
    t = np.concatenate([r.t - r.t[0] for r in recs])
    known = []
    for name in inputs:
        if not any(name in r.columns for r in recs):
            raise DiagnosisError(f"--input {name!r} is not a column of any recording")
        # A file without the column had no such input applied (e.g. no external pulses).
        known.append(np.concatenate([r.columns.get(name, np.zeros(len(r.y))) for r in recs]))

    def build(window: int) -> Problem:
        parts = [savgol_derivatives(r.x, dt, window) for r in recs if r.x is not None]
        x, v, a = (np.concatenate([p[i] for p in parts]) for i in range(3))
        free_names = list(spec.free) + [f"input:{n}" for n in inputs]
        free_cols = [_term(n, x, v, a) for n in spec.free] + known
        refit_names = [n for n in spec.terms if n in spec.values]
        refit_cols = [_term(n, x, v, a) for n in refit_names]
        base = np.zeros_like(y)
        for n in refit_names:
            base = base + spec.values[n] * _term(n, x, v, a)
        return Problem(
            files=[r.name for r in recs], file_id=file_id, t=t, dt=dt, y=y, base=base,
            free=Terms(free_names, _stack(free_cols, len(y))),
            refit=Terms(refit_names, _stack(refit_cols, len(y)),
                        {n: spec.values[n] for n in refit_names}),
            x=x, v=v, a=a, normal=None, phase=None, block=block, holdout_blocks=hold,
            train_blocks=train, fold=fold, measured=measured, motion=motion,
            nominal_kind="lumped")

    plain: dict[int, float] = {}
    lagged: dict[int, float] = {}
    built: dict[int, Problem] = {}
    for window in SG_WINDOWS:
        if window >= min(len(r.y) for r in recs) // 2:
            break
        prob = build(window)
        built[window] = prob
        plain[window] = _window_score(prob, lagged=False)
        lagged[window] = _window_score(prob, lagged=True)
    if not built:
        raise DiagnosisError("recordings too short for a derivative estimate")
    w0 = min(plain, key=lambda w: plain[w])
    w1 = min(lagged, key=lambda w: lagged[w])
    prob = built[w0]
    prob.window = w0
    if w1 != w0:
        # A lag in the measured signal makes over-smoothed derivatives look best; the lag
        # candidate is also scored with the window chosen as if short delays were modelled.
        prob.alt = built[w1]
        prob.alt.window = w1
        prob.alt.nominal_parameters = dict(prob.refit.values)
    prob.nominal_parameters = dict(prob.refit.values)
    return prob


def _window_score(prob: Problem, *, lagged: bool) -> float:
    """Return the cross-validated error of the nominal regressors (and delayed copies)."""
    both = np.column_stack([prob.free.matrix, prob.refit.matrix])
    if lagged:
        both = np.column_stack([both] + [
            prob.per_file(partial(delay, samples=k), both) for k in (2, 5, 10, 20)])
    p = both.shape[1]
    design = Design(A=both, target=prob.y, offset=np.zeros(prob.n), lb=np.full(p, -np.inf),
                    ub=np.full(p, np.inf), labels=[str(i) for i in range(p)])
    return fit_design(prob, design).cv_total


def _stack(cols: list[F64], n: int) -> F64:
    return np.column_stack(cols) if cols else np.zeros((n, 0))
