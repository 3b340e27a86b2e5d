"""Nominal models: ``lumped`` terms of a motion signal fitted by least squares, and ``swab``.

``lumped:mass,damper,spring,offset`` models the measured signal as m·ẍ + c·ẋ + k·x + b.
A term written ``name=value`` (``damper=203.5``) is a *nominal parameter*: it is held at
that value by the nominal model, and only refitted when testing ``parameter_error``.
Bare terms are always fitted. Velocity and acceleration come from a Savitzky–Golay fit
whose window is chosen by the cross-validated error of the nominal model itself, because
plain finite differences of a noisy position are mostly noise.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from physics.discrepancy.builder import LUMPED_TERMS, LumpedBuilder, LumpedSpec
from physics.discrepancy.derivatives import prefilter_choice
from physics.discrepancy.fitting import Design, fit_design
from physics.discrepancy.problem import DiagnosisError, Problem, Recording, make_blocks
from physics.discrepancy.signals import F64, SG_WINDOWS, delay

__all__ = ["LUMPED_TERMS", "LumpedSpec", "lumped_problem", "parse_nominal"]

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


def lumped_problem(recs: list[Recording], spec: LumpedSpec, *, holdout: float,
                   inputs: tuple[str, ...] = (), measured: str = "y",
                   motion: str = "x", force: dict[str, object] | None = None) -> Problem:
    """Stack recordings into a lumped-model problem, choosing each one's derivatives.

    ``force`` (``{"window": w}`` or ``{"windows": [...]}``, plus ``"cutoff_hz"`` /
    ``"cutoffs_hz"`` for a prefilter) skips the choice and builds the problem as a report
    says it was built (``tipforce diagnose apply``).
    """
    for r in recs:
        if r.x is None:
            raise DiagnosisError(f"{r.name}: the lumped nominal needs a motion column (--motion)")
        if len(r.y) < 50:
            raise DiagnosisError(f"{r.name}: only {len(r.y)} samples; need at least 50")
    dts = [float(np.median(np.diff(r.t))) for r in recs]
    dt = float(np.median(dts))
    if any(abs(d - dt) > 0.05 * dt for d in dts):
        raise DiagnosisError(f"recordings have different sample rates ({dts}); resample first")
    known = []
    for name in inputs:
        if not any(name in r.columns for r in recs):
            raise DiagnosisError(f"--input {name!r} is not a column of any recording")
        # A file without the column had no such input applied (e.g. no external pulses).
        known.append(np.concatenate([r.columns.get(name, np.zeros(len(r.y))) for r in recs]))
    build = LumpedBuilder(recs=recs, spec=spec, inputs=inputs, known=known, dt=dt,
                          blocks=make_blocks([len(r.y) for r in recs], holdout),
                          measured=measured, motion=motion)
    n = len(recs)
    if force is not None:
        return _forced(build, force, n)
    plain: dict[int, F64] = {}
    lagged: dict[int, F64] = {}
    for window in SG_WINDOWS:
        if window >= min(len(r.y) for r in recs) // 2:
            break
        prob = build.savgol([window] * n)
        plain[window] = _window_scores(prob, lagged=False)
        lagged[window] = _window_scores(prob, lagged=True)
    if not plain:
        raise DiagnosisError("recordings too short for a derivative estimate")
    # Per recording; ties (within 0.1 %) go to the shortest window: it smears load events
    # least.
    w0, w1 = [], []
    for i in range(n):
        top = min(plain[w][i] for w in plain)
        w0.append(min(w for w in plain if plain[w][i] <= top * 1.001))
        w1.append(min(lagged, key=lambda w: lagged[w][i]))
    prob = build.savgol(w0)
    if w1 != w0:
        # A lag in the measured signal makes over-smoothed derivatives look best; the lag
        # candidate is also scored with the windows chosen as if short delays were modelled.
        prob.alt = build.savgol(w1)
        prob.alt.nominal_parameters = dict(prob.refit.values)
    prob.nominal_parameters = dict(prob.refit.values)
    total = float(sum(plain[w][i] for i, w in enumerate(w0)))
    prob.derivatives = {"method": "savgol", "window_samples": w0[0] if len(set(w0)) == 1
                        else w0, "cv_unexplained": round(_unexplained(prob, total), 6)}
    svf = prefilter_choice(recs, prob, build, w0)
    return svf if svf is not None else prob


def _forced(build: LumpedBuilder, force: dict[str, object], n: int) -> Problem:
    """Build the problem with the derivatives a report names."""
    raw_w = force.get("windows", [force.get("window", SG_WINDOWS[0])] * n)
    windows = [int(str(w)) for w in raw_w] if isinstance(raw_w, list) else [int(str(raw_w))] * n
    if len(windows) != n:
        windows = [windows[0]] * n
    cut = force.get("cutoffs_hz", [force["cutoff_hz"]] * n if "cutoff_hz" in force else None)
    if isinstance(cut, list) and any(c is not None for c in cut):
        cutoffs = [None if c is None else float(str(c)) for c in cut]
        prob = build.prefiltered((cutoffs * n)[:n] if len(cutoffs) != n else cutoffs, windows)
    else:
        prob = build.savgol(windows)
    prob.nominal_parameters = dict(prob.refit.values)
    return prob


def _window_scores(prob: Problem, *, lagged: bool) -> F64:
    """Return each recording's cross-validated error of the nominal regressors (+ delays)."""
    both = np.column_stack([prob.free.matrix, prob.refit.matrix])
    if lagged:
        both = np.column_stack([both] + [
            prob.per_file(partial(delay, samples=k), both) for k in (2, 5, 10, 20)])
    p = both.shape[1]
    design = Design(A=both, target=prob.y, offset=np.zeros(prob.n), lb=np.full(p, -np.inf),
                    ub=np.full(p, np.inf), labels=[str(i) for i in range(p)])
    cv = fit_design(prob, design).cv
    # The file of each training block (blocks are contiguous runs inside one file).
    first = {int(b): int(prob.file_id[np.argmax(prob.block == b)]) for b in prob.train_blocks}
    out = np.zeros(len(prob.files))
    for b, e in zip(prob.train_blocks, cv, strict=True):
        out[first[int(b)]] += float(e)
    return out


def _unexplained(prob: Problem, cv_total: float) -> float:
    """Return a cross-validated squared error as a share of the target's variance."""
    train = np.isin(prob.block, prob.train_blocks)
    yt = prob.y[train]
    return cv_total / (float(np.sum((yt - yt.mean()) ** 2)) or 1.0)
