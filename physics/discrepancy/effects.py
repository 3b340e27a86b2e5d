"""The candidate library: one bank of columns (or a transform) per vocabulary effect.

Each effect is made linear in its weights with fixed grids of memory operators, so one
least-squares solve scores it; the nonlinear parameters (time constants, radii, velocity
scales) live on the grids. Bounds keep every bank physical — friction and hysteresis
dissipate energy, relaxation moduli are positive, saturation only ever pulls the
measured value back toward the clip level — which is also what keeps the banks from
imitating each other (a sensor lag looks like a *negative* relaxation modulus).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import (
    F64,
    delay,
    log_grid,
    lowpass,
    play_bank,
    powerlaw_state,
    relaxation_state,
)

#: The vocabulary, in the order candidates are reported when they tie.
VOCABULARY = ("coulomb_friction", "hysteresis", "viscoelastic_relaxation",
              "nonlinear_stiffness", "sensor_lag", "sensor_drift", "saturation",
              "parameter_error", "none")
BANK_EFFECTS = VOCABULARY[:7]

Transform = Callable[[F64], F64]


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


def _signed(q: int, orient: float) -> tuple[F64, F64]:
    """Return bounds that make q weights non-negative in the physical orientation."""
    if orient >= 0:
        return np.zeros(q), np.full(q, np.inf)
    return np.full(q, -np.inf), np.zeros(q)


def _variant(effect: str, label: str, cols: list[F64], names: list[str],
             bounds: tuple[F64, F64], **params: float) -> Variant:
    return Variant(effect=effect, label=label, cols=np.column_stack(cols), lb=bounds[0],
                   ub=bounds[1], names=names, params=dict(params))


def friction(ctx: Context) -> list[Variant]:
    """Dry friction: smoothed sign(v) and Stribeck bumps, optionally × normal force."""
    v, vs = ctx.prob.v, ctx.v_scale
    scales = vs * np.array([0.002, 0.006, 0.02, 0.06])
    bumps = vs * np.array([0.03, 0.1, 0.3])
    cols = [np.tanh(v / s) for s in scales]
    sgn = np.tanh(v / scales[0])
    cols += [np.exp(-((v / b) ** 2)) * sgn for b in bumps]
    names = [f"tanh(v/{s:.3g})" for s in scales] + [f"stribeck({b:.3g})" for b in bumps]
    # Presliding (Dahl/LuGre bristles): a stop operator whose radius is a micro-slip, which
    # keeps the stuck force through holds where sign(v) would drop to zero.
    radii = ctx.x_range * np.array([0.0005, 0.002, 0.006])
    stops = ctx.prob.per_file(lambda s: play_bank(s, radii), ctx.prob.x) / radii
    cols += [stops[:, i] for i in range(len(radii))]
    names += [f"presliding(r={r:.3g})" for r in radii]
    lb, ub = _signed(len(cols), ctx.orient)
    if "damper" not in ctx.prob.free.names + ctx.prob.refit.names:
        cols.append(v)
        names.append("viscous")
        lb, ub = np.append(lb, -np.inf), np.append(ub, np.inf)
    out = [_variant("coulomb_friction", "sign/Stribeck bank", cols, names, (lb, ub))]
    if ctx.prob.normal is not None:
        fn = ctx.prob.normal
        loaded = [c * fn for c in cols]
        out.append(_variant("coulomb_friction", "load-dependent bank", loaded,
                            [f"{n}*Fn" for n in names], (lb, ub)))
    return out


def hysteresis(ctx: Context) -> list[Variant]:
    """Rate-independent hysteresis: stop operators (Prandtl–Ishlinskii) on the motion."""
    # Radii start above the micro-slip of dry friction: material hysteresis changes over a
    # visible part of the stroke, which is what tells it apart from friction.
    radii = ctx.x_range * np.array([0.015, 0.03, 0.06, 0.12, 0.25, 0.4])
    bank = ctx.prob.per_file(lambda s: play_bank(s, radii), ctx.prob.x)
    cols = [bank[:, i] for i in range(len(radii))]
    out = [_variant("hysteresis", "stop-operator bank", cols,
                    [f"stop(r={r:.3g})" for r in radii], _signed(len(cols), ctx.orient))]
    if ctx.prob.nominal_kind == "swab":
        # A sensor's own loop (the FSR reads high on unloading): stops on the predicted force.
        yr = float(np.ptp(ctx.prediction)) or 1.0
        fr = yr * np.array([0.01, 0.03, 0.08, 0.2])
        fb = ctx.prob.per_file(lambda s: play_bank(s, fr), ctx.prediction)
        out.append(_variant("hysteresis", "stop operators on the predicted signal",
                            [fb[:, i] for i in range(len(fr))],
                            [f"stopF(r={r:.3g})" for r in fr], _signed(len(fr), 1.0)))
    return out


def relaxation(ctx: Context) -> list[Variant]:
    """Fading memory: Maxwell branches on a log τ grid plus power-law kernels."""
    dt = ctx.prob.dt
    # Branches faster than the derivative filter are a damper in disguise: start above it.
    tau_min = max(5 * dt, 0.5 * ctx.prob.window * dt)
    # ... and reach the record length: relaxation tests hold for tens of minutes, and a
    # kernel started by a load change is told from a drift by when it starts, not by τ.
    tau_max = max(min(ctx.durations), 8 * tau_min)
    n_tau = int(np.clip(round(3 * np.log10(tau_max / tau_min)) + 1, 6, 12))
    taus = log_grid(tau_min, tau_max, n_tau)
    x = ctx.prob.x
    # Each branch less its viscous limit τ·ẋ (when the nominal has a damper): what is left
    # is the memory itself, so a fast branch cannot stand in for the nominal damper.
    visc = 1.0 if "damper" in ctx.prob.free.names + ctx.prob.refit.names else 0.0
    cols = [ctx.prob.per_file(partial(relaxation_state, tau=float(tau), dt=dt), x)
            - visc * float(tau) * ctx.prob.v for tau in taus]
    names = [f"maxwell(tau={tau:.3g})" for tau in taus]
    for alpha in (0.3, 0.6):
        cols.append(ctx.prob.per_file(partial(powerlaw_state, alpha=alpha, t0=5 * dt, dt=dt), x))
        names.append(f"powerlaw(alpha={alpha})")
    out = [_variant("viscoelastic_relaxation", "Prony + power-law bank", cols, names,
                    _signed(len(cols), ctx.orient))]
    if ctx.prob.normal is not None:
        out.append(_creep(ctx))
    return out


def loaded_time(prob: Problem) -> F64:
    """Return the time since the current contact began (0 out of contact), per sample."""
    fn = prob.normal if prob.normal is not None else np.zeros(prob.n)
    touching = fn > 0.05 * (float(np.max(fn)) or 1.0)
    out = np.zeros(prob.n)
    start = 0.0
    new_file = np.r_[True, np.diff(prob.file_id) != 0]
    begins = touching & (new_file | ~np.r_[False, touching[:-1]])
    for i in range(prob.n):
        if begins[i]:
            start = prob.t[i]
        out[i] = prob.t[i] - start if touching[i] else 0.0
    return out


def _creep(ctx: Context) -> Variant:
    """Creep and stress relaxation under a held load: the prediction × a function of load time."""
    tl = loaded_time(ctx.prob)
    dt = ctx.prob.dt
    cols, names = [], []
    for t0 in log_grid(10 * dt, max(min(ctx.durations) / 4, 20 * dt), 4):
        cols.append(ctx.prediction * np.log10(1.0 + tl / t0))
        names.append(f"creep(log, t0={t0:.3g})")
        cols.append(ctx.prediction * (1.0 - np.exp(-tl / t0)))
        names.append(f"creep(exp, tau={t0:.3g})")
    q = len(cols)
    # Either sign: a sensor creeps up, a sponge under a held press relaxes down.
    return _variant("viscoelastic_relaxation", "creep under load", cols, names,
                    (np.full(q, -np.inf), np.full(q, np.inf)))


def stiffness(ctx: Context) -> list[Variant]:
    """Static nonlinearity in the deformation: polynomial and contact-power terms."""
    x = ctx.prob.x
    centre, scale = float(np.median(x)), ctx.x_range / 2
    z = (x - centre) / scale
    cols = [z**2, z**3, z**4]
    names = ["x^2", "x^3", "x^4"]
    if float(np.min(x)) >= -0.02 * ctx.x_range:  # a one-sided deformation (penetration)
        pos = np.maximum(x, 0.0) / (2 * scale)
        cols += [pos**1.5, pos**2.5]
        names += ["x^1.5", "x^2.5"]
    q = len(cols)
    return [_variant("nonlinear_stiffness", "power bank", cols, names,
                     (np.full(q, -np.inf), np.full(q, np.inf)))]


#: The longest lag or delay a force sensor and its amplifier may have, s. Sensors respond
#: in milliseconds; a "lag" of seconds on a quasi-static test is a material memory (or a
#: wrong model), never a sensor, so it is not offered.
MAX_SENSOR_LAG_S = 0.5


def lag(ctx: Context) -> list[Variant]:
    """Sensor dynamics: the whole prediction through a first-order lag or a delay."""
    dt = ctx.prob.dt
    empty = np.zeros((ctx.prob.n, 0))
    out = []
    # Dense grids: a mis-set delay leaves an error ∝ dF/dt, which the choice of derivative
    # window (see Problem.alt) then tries to hide.
    for k in (1, 2, 3, 4, 6, 8, 11, 16, 22, 32, 45, 64):
        tau = k * dt
        if tau > MAX_SENSOR_LAG_S:
            break
        out.append(Variant("sensor_lag", f"first-order lag {tau:.3g} s", empty, np.zeros(0),
                           np.zeros(0), [], transform=partial(lowpass, tau=tau, dt=dt),
                           params={"tau_s": tau}))
    for d in (1, 2, 3, 4, 6, 8, 11, 16, 22, 32, 45):
        if d * dt > MAX_SENSOR_LAG_S:
            break
        out.append(Variant("sensor_lag", f"delay {d * dt:.3g} s", empty, np.zeros(0),
                           np.zeros(0), [], transform=partial(delay, samples=d),
                           params={"delay_s": d * dt}))
    return out


def drift(ctx: Context) -> list[Variant]:
    """Slow sensor drift: per-file trends in time and a gain that changes with time."""
    prob = ctx.prob
    cols, names = [], []
    has_offset = "offset" in prob.free.names + prob.refit.names
    for f, sl in enumerate(prob.file_slices()):
        t = prob.t[sl]
        T = max(float(t[-1]), prob.dt)
        funcs: list[tuple[str, F64]] = [("t", t / T), ("t^2", (t / T) ** 2),
                                        ("1-exp(-t/0.2T)", 1 - np.exp(-t / (0.2 * T)))]
        if f > 0 or not has_offset:
            funcs.append(("1", np.ones_like(t)))
        for name, col in funcs:
            full = np.zeros(prob.n)
            full[sl] = col
            cols.append(full)
            names.append(f"{name}[{f}]")
    if prob.nominal_kind == "lumped":
        # A gain drifting with time. Not for swab: under a steady press it is what sponge
        # relaxation and FSR creep look like, and the vocabulary names those relaxation.
        cols.append(ctx.prediction * prob.t / max(ctx.durations))
        names.append("gain*t")
    q = len(cols)
    return [_variant("sensor_drift", "trend bank", cols, names,
                     (np.full(q, -np.inf), np.full(q, np.inf)))]


def saturation(ctx: Context) -> list[Variant]:
    """Clipping of the measured signal: hinges of the prediction above/below levels."""
    yhat = ctx.prediction
    hi = np.percentile(yhat, [70, 85, 93, 97, 99.5])
    lo = np.percentile(yhat, [0.5, 3, 7, 15, 30])
    cols = [np.maximum(yhat - c, 0.0) for c in hi] + [np.maximum(c - yhat, 0.0) for c in lo]
    names = [f"clip_hi({c:.3g})" for c in hi] + [f"clip_lo({c:.3g})" for c in lo]
    lb = np.array([-1.0] * len(hi) + [0.0] * len(lo))
    ub = np.array([0.0] * len(hi) + [1.0] * len(lo))
    return [_variant("saturation", "hinge bank", cols, names, (lb, ub))]


#: A clip flattens the measured signal: beyond the level its slope against the prediction
#: is at most 1 − FLAT. A hinge that only bends the slope is a softening of the force
#: (friction, a soft spring), which other banks name.
FLAT = 0.7


def _level(name: str) -> float:
    """Return the level written in a hinge column's name, e.g. ``clip_hi(3.5)|late`` → 3.5."""
    return float(name.split("(", 1)[1].split(")", 1)[0])


def clip_is_flat(coef: dict[str, float], ctx: Context) -> bool:
    """Return whether the measured signal is flat where the hinges act (a clip, not a bend).

    Above the highest active upper hinge (below the lowest active lower one) the measured
    signal of a clipped sensor no longer follows the prediction: its slope against it is
    at most 1 − FLAT. Friction or a soft spring bends the force but it keeps rising.
    """
    y, yhat = ctx.prob.y, ctx.prediction
    for side, sign in (("clip_hi", 1.0), ("clip_lo", -1.0)):
        active = [_level(k.split(":", 1)[1]) for k, w in coef.items()
                  if k.startswith(f"saturation:{side}") and abs(w) > 0.05]
        if not active:
            continue
        level = max(active) if sign > 0 else min(active)
        region = (yhat - level) * sign > 0
        if np.count_nonzero(region) < 20 or np.ptp(yhat[region]) <= 0:
            continue
        slope = float(np.polyfit(yhat[region], y[region], 1)[0])
        if slope > 1.0 - FLAT:
            return False
    return True


#: Checks a fitted bank must pass to be offered: a symptom of a wrong model is no answer.
PLAUSIBLE: dict[str, Callable[[dict[str, float], Context], bool]] = {"saturation": clip_is_flat}


def gates(prob: Problem) -> dict[str, F64]:
    """Return indicator columns of parts of the data an effect may be confined to."""
    late = np.zeros(prob.n)
    for sl in prob.file_slices():
        t = prob.t[sl]
        late[sl] = t > 0.5 * t[-1]
    high = (prob.x > np.median(prob.x)).astype(float)
    return {"late": late, "early": 1.0 - late, "high": high, "low": 1.0 - high}


GATE_TEXT = {"late": "late (t > T/2)", "early": "early (t < T/2)", "high": "x above its median",
             "low": "x below its median"}


def prepared(variants: list[Variant], prob: Problem) -> list[Variant]:
    """Return variants whose columns went through the problem's prefilter (if it has one)."""
    if prob.colfilter is None:
        return variants
    return [Variant(effect=v.effect, label=v.label, cols=prob.prepare(v.cols), lb=v.lb,
                    ub=v.ub, names=v.names, transform=v.transform, params=dict(v.params),
                    gate=v.gate) for v in variants]


def gated(variants: list[Variant], prob: Problem) -> list[Variant]:
    """Return each column variant as is and confined to each gate."""
    out = list(variants)
    for v in variants:
        if v.transform is not None or v.effect == "sensor_drift":
            continue
        for name, g in gates(prob).items():
            out.append(Variant(effect=v.effect, label=f"{v.label}, only {GATE_TEXT[name]}",
                               cols=v.cols * g[:, None], lb=v.lb, ub=v.ub,
                               names=[f"{n}|{name}" for n in v.names], params=dict(v.params),
                               gate=name))
    return out


#: Banks whose columns do not depend on the current prediction (computed once).
#: (Relaxation is static too unless the creep columns, built on the prediction, are in.)
STATIC_BANKS = ("coulomb_friction", "viscoelastic_relaxation",
                "nonlinear_stiffness", "sensor_lag")

BANKS: dict[str, Callable[[Context], list[Variant]]] = {
    "coulomb_friction": friction,
    "hysteresis": hysteresis,
    "viscoelastic_relaxation": relaxation,
    "nonlinear_stiffness": stiffness,
    "sensor_lag": lag,
    "sensor_drift": drift,
    "saturation": saturation,
}
