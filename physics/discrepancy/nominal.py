"""Nominal models: ``lumped`` terms of a motion signal fitted by least squares, and ``swab``.

``lumped:mass,damper,spring,offset`` models the measured signal as m·ẍ + c·ẋ + k·x + b.
A term written ``name=value`` (``damper=203.5``) is a *nominal parameter*: it is held at
that value by the nominal model, and only refitted when testing ``parameter_error``.
Bare terms are always fitted. Velocity and acceleration come from a Savitzky–Golay fit
whose window is chosen by the cross-validated error of the nominal model itself, because
plain finite differences of a noisy position are mostly noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from physics.discrepancy.fitting import Design, fit_design
from physics.discrepancy.problem import DiagnosisError, Problem, Recording, Terms, make_blocks
from physics.discrepancy.signals import (
    F64,
    SG_WINDOWS,
    delay,
    savgol_derivatives,
    spectral_filter,
)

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
                   motion: str = "x", force: dict[str, float | str] | None = None) -> Problem:
    """Stack recordings into a lumped-model problem, choosing the derivative window.

    ``force`` (``{"window": w}``, plus ``"cutoff_hz"`` for a prefilter) skips the choice and
    builds the problem as a report says it was built (``tipforce diagnose apply``).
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
    block, hold, train, fold = make_blocks([len(r.y) for r in recs], holdout)
    file_id = np.concatenate([np.full(len(r.y), i) for i, r in enumerate(recs)]).astype(np.int64)
    y = np.concatenate([r.y for r in recs])
    raw_x = np.concatenate([r.x for r in recs if r.x is not None])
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
        prob = Problem(
            files=[r.name for r in recs], file_id=file_id, t=t, dt=dt, y=y, base=base,
            free=Terms(free_names, _stack(free_cols, len(y))),
            refit=Terms(refit_names, _stack(refit_cols, len(y)),
                        {n: spec.values[n] for n in refit_names}),
            x=x, v=v, a=a, normal=None, phase=None, block=block, holdout_blocks=hold,
            train_blocks=train, fold=fold, measured=measured, motion=motion,
            nominal_kind="lumped")
        prob.pin_event_blocks(raw_x)
        return prob

    def build_prefiltered(cutoff: float, window: int) -> Problem:
        """The same problem with every side of the equation through one low-pass.

        The effect banks see the motion through a wider low-pass (3× the cutoff): their
        columns are nonlinear in it and are filtered after they are formed, the way the
        force was; the same filter on x first would drop the harmonics a nonlinearity makes.
        """
        prob = build(window)
        wide = min(3.0 * cutoff, 0.45 / dt)
        prob.x, prob.v, prob.a = (
            np.concatenate([spectral_filter(r.x, dt, wide, k) for r in recs if r.x is not None])
            for k in range(3))
        sl = prob.file_slices()
        filt = partial(spectral_filter, dt=dt, cutoff=cutoff)
        x, v, a = (np.concatenate([spectral_filter(r.x, dt, cutoff, k) for r in recs
                                   if r.x is not None]) for k in range(3))
        weight = np.ones(len(y))
        edge = int(min(np.ceil(2.0 / (cutoff * dt)), min(s.stop - s.start for s in sl) // 10))
        for s in sl:
            weight[s.start:s.start + edge] = 0.0
            weight[s.stop - edge:s.stop] = 0.0
        free_cols = [_term(n, x, v, a) for n in spec.free] + [prob.per_file(filt, k)
                                                             for k in known]
        refit_cols = [_term(n, x, v, a) for n in prob.refit.names]
        base = np.zeros_like(y)
        for n in prob.refit.names:
            base = base + spec.values[n] * _term(n, x, v, a)
        w = weight[:, None]
        prob.free = Terms(prob.free.names, _stack(free_cols, len(y)) * w)
        prob.refit = Terms(prob.refit.names, _stack(refit_cols, len(y)) * w, prob.refit.values)
        prob.y = prob.per_file(filt, y) * weight
        prob.base = base * weight
        prob.colfilter, prob.weight = filt, weight
        return prob

    if force is not None:
        window = int(force["window"])
        if "cutoff_hz" in force:
            prob = build_prefiltered(float(force["cutoff_hz"]), window)
        else:
            prob = build(window)
        prob.window = window
        prob.nominal_parameters = dict(prob.refit.values)
        return prob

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
    # Ties (within 0.1 %) go to the shortest window: it smears load events least.
    top = min(plain.values())
    w0 = min(w for w in plain if plain[w] <= top * 1.001)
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
    prob.derivatives = {"method": "savgol", "window_samples": w0,
                        "cv_unexplained": round(_unexplained(prob, plain[w0]), 6)}
    svf = _prefilter_choice(recs, prob, partial(build_prefiltered, window=w0))
    return svf if svf is not None else prob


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


def _unexplained(prob: Problem, cv_total: float) -> float:
    """Return a cross-validated squared error as a share of the target's variance."""
    train = np.isin(prob.block, prob.train_blocks)
    yt = prob.y[train]
    return cv_total / (float(np.sum((yt - yt.mean()) ** 2)) or 1.0)


def _motion_band(recs: list[Recording], dt: float) -> float:
    """Return the frequency below which 99 % of the (detrended) motion's power lies."""
    out = 0.0
    for r in recs:
        assert r.x is not None
        n = len(r.x)
        power = np.abs(np.fft.rfft(r.x - np.linspace(r.x[0], r.x[-1], n))) ** 2
        f = np.fft.rfftfreq(n, dt)
        cum = np.cumsum(power) / (float(power.sum()) or 1.0)
        out = max(out, float(f[min(int(np.searchsorted(cum, 0.99)), len(f) - 1)]))
    return out


#: Prefiltered equation error replaces the smoothed derivatives only when the parameters
#: fitted with the latter miss the prefiltered equation by this much (share of variance)
#: and by this factor: biased derivatives, not noise, then dominate the nominal residual.
PREFILTER_MARGIN = 0.25
PREFILTER_FACTOR = 2.0


def _prefilter_choice(recs: list[Recording], sg: Problem,
                      build: Callable[[float], Problem]) -> Problem | None:
    """Return the prefiltered problem when the data say the smoothed derivatives are biased.

    Smoothed derivatives attenuate ẍ and ẋ in band while the measured force is left as it
    is, which for a lightly damped resonance sampled ~10× above it wipes out the very
    nonlinearity being sought. The check is on held-in data and needs no model of the
    effect: the nominal parameters fitted with the Savitzky–Golay derivatives are put into
    the prefiltered equation (the same low-pass on force and on every term, derivatives
    taken exactly in the frequency domain). If the derivatives were sound, those
    parameters fit it about as well as its own least-squares fit does.
    """
    dt = sg.dt
    nyquist = 0.5 / dt
    lo = _motion_band(recs, dt)
    if lo <= 0 or lo >= 0.8 * nyquist:
        return None
    sg_train = ~sg.holdout_mask
    coef, *_ = np.linalg.lstsq(sg.free.matrix[sg_train], (sg.y - sg.base)[sg_train],
                               rcond=None)
    scores: dict[float, tuple[float, float, Problem]] = {}
    for cutoff in np.geomspace(lo, 0.8 * nyquist, 4):
        prob = build(float(cutoff))
        B = prob.free.matrix
        train = ~prob.holdout_mask
        yt = (prob.y - prob.base)[train]
        own, *_ = np.linalg.lstsq(B[train], yt, rcond=None)
        den = float(np.sum((yt - yt.mean()) ** 2)) or 1.0
        u_own = float(np.sum((yt - B[train] @ own) ** 2)) / den
        u_sg = float(np.sum((yt - B[train] @ coef) ** 2)) / den
        scores[float(cutoff)] = (u_own, u_sg, prob)
    best = min(scores, key=lambda c: scores[c][0])
    u_own, u_sg, prob = scores[best]
    sg.derivatives["prefilter_check"] = {
        f"{c:.4g} Hz": {"own_fit": round(a, 5), "savgol_parameters": round(b, 5)}
        for c, (a, b, _) in scores.items()}
    if u_sg - u_own < PREFILTER_MARGIN or u_sg < PREFILTER_FACTOR * u_own:
        return None
    prob.window = sg.window
    prob.nominal_parameters = dict(prob.refit.values)
    prob.derivatives = {
        "method": "prefilter", "cutoff_hz": round(best, 6),
        "why": (f"the mass/damper/spring fitted with smoothed derivatives leave "
                f"{100 * u_sg:.0f} % of the prefiltered force unexplained, its own fit "
                f"{100 * u_own:.0f} %: the smoothed derivatives are biased here"),
        "savgol": {k: v for k, v in sg.derivatives.items()}}
    return prob


def _stack(cols: list[F64], n: int) -> F64:
    return np.column_stack(cols) if cols else np.zeros((n, 0))
