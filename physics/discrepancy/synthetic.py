"""Simulated lumped recordings with one concealed effect (or none): the diagnosis's test bed.

A mass–spring–damper is driven along a random motion (strokes at varied speeds, holds,
reversals); the measured force is m·ẍ + c·ẋ + k·x + b plus an effect in one of several
functional forms, then sensor noise. Every recording made here is *simulated* and says so
in its ``source`` column. ``active`` marks the samples where the effect acts, to check
that the located segments overlap it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from physics.discrepancy.signals import (
    F64,
    delay,
    lowpass,
    play_bank,
    powerlaw_state,
    relaxation_state,
)

FORMS: dict[str, tuple[str, ...]] = {
    "coulomb_friction": ("coulomb", "stribeck", "lugre", "tanh"),
    "hysteresis": ("bouc_wen", "prandtl"),
    "viscoelastic_relaxation": ("zener", "prony2", "powerlaw"),
    "nonlinear_stiffness": ("cubic", "hertz", "exp"),
    "sensor_lag": ("first_order", "delay", "second_order"),
    "sensor_drift": ("linear", "exp", "gain"),
    "saturation": ("hard_hi", "both", "soft"),
    "parameter_error": ("spring", "damper_mass"),
    "backlash": ("play",),
    "dead_zone": ("clearance",),
    "none": ("none",),
}
SENSOR = ("sensor_lag", "sensor_drift", "saturation")


@dataclass(frozen=True)
class Case:
    """One concealed-effect case: effects with their forms, where they act, and a seed."""

    name: str
    effects: tuple[tuple[str, str], ...]  # (effect, form)
    where: str = "all"  # all | contact (only while x above a level) | late (last 40 %)
    seed: int = 0
    one_sided: bool = False  # motion stays at x ≥ 0 (a penetration)

    @property
    def truth(self) -> tuple[str, ...]:
        return tuple(e for e, _ in self.effects) or ("none",)


@dataclass
class Synthetic:
    """A simulated recording, the nominal model to diagnose it with, and where the effect acts."""

    frame: pd.DataFrame
    nominal: str
    active: NDArray[np.bool_]


def motion(rng: np.random.Generator, fs: float, duration: float, *, one_sided: bool) -> F64:
    """Return a position path of smooth strokes at varied speeds with holds between them."""
    n = int(duration * fs)
    x = np.empty(0)
    level = 0.02
    while len(x) < n:
        target = rng.uniform(0.0, 0.04) if one_sided else rng.uniform(-0.02, 0.02)
        speed = float(np.exp(rng.uniform(np.log(0.01), np.log(0.15))))
        steps = max(int(abs(target - level) / speed * fs), 5)
        s = np.linspace(0, 1, steps)
        x = np.concatenate([x, level + (target - level) * (10 * s**3 - 15 * s**4 + 6 * s**5)])
        level = target
        if rng.random() < 0.5:
            x = np.concatenate([x, np.full(int(rng.uniform(0.2, 2.0) * fs), level)])
        if rng.random() < 0.3:  # small oscillation: fast reversals at small amplitude
            k = int(rng.uniform(0.5, 1.5) * fs)
            f = rng.uniform(1.0, 4.0)
            env = np.sin(np.pi * np.arange(k) / k) ** 2  # starts and ends at rest
            osc = rng.uniform(0.001, 0.004) * env * np.sin(2 * np.pi * f * np.arange(k) / fs)
            x = np.concatenate([x, level + osc])
    return x[:n]


def _bouc_wen(x: F64, delta: float, n_exp: float) -> F64:
    z = np.zeros_like(x)
    for i in range(1, len(x)):
        dx = x[i] - x[i - 1]
        zi = z[i - 1]
        beta = 0.5 + 0.5 * np.sign(dx * zi)
        z[i] = np.clip(zi + dx / delta * (1 - abs(zi) ** n_exp * (beta + 0.0)), -1.0, 1.0)
    return z


def _lugre(v: F64, dt: float, fc: float, fs: float, vs: float, sigma0: float) -> F64:
    z = 0.0
    out = np.zeros_like(v)
    for i, vi in enumerate(v):
        g = fc + (fs - fc) * np.exp(-((vi / vs) ** 2))
        # Implicit step: the bristle equation is stiff at high σ0.
        z = (z + dt * vi) / (1 + dt * sigma0 * abs(vi) / g)
        out[i] = sigma0 * z
    return out


def _visible(d: F64, nominal: F64, gate: NDArray[np.bool_], fs: float) -> NDArray[np.bool_]:
    """Return where an effect shows: its part the nominal terms cannot absorb, if large."""
    coef, *_ = np.linalg.lstsq(nominal, d, rcond=None)
    rest = d - nominal @ coef
    k = max(int(0.2 * fs), 1)
    smooth = np.sqrt(np.convolve(rest**2, np.ones(k) / k, mode="same"))
    if not np.any(smooth > 0):
        return np.zeros_like(gate)
    return np.asarray((smooth > 0.25 * smooth.max()) & gate, dtype=bool)


def simulate(case: Case, *, fs: float = 500.0, duration: float = 40.0) -> Synthetic:
    """Simulate one case: the recording (CSV-ready), the nominal spec and the active mask."""
    rng = np.random.default_rng(case.seed)
    dt = 1.0 / fs
    x = motion(rng, fs, duration, one_sided=case.one_sided)
    t = np.arange(len(x)) * dt
    v = np.gradient(x, dt)
    a = np.gradient(v, dt)
    m, c, k, b = rng.uniform(1, 3), rng.uniform(10, 30), rng.uniform(500, 1500), 0.5
    f = m * a + c * v + k * x + b
    f0 = f.copy()
    scale = float(np.std(f))
    if case.where == "contact":
        gate = x > np.percentile(x, 40)
    elif case.where == "late":
        gate = t > 0.6 * t[-1]
    else:
        gate = np.ones_like(x, dtype=bool)
    nominal = "lumped:mass,damper,spring,offset"
    active = np.zeros_like(x, dtype=bool)
    amp = rng.uniform(0.12, 0.25) * scale
    xr = float(np.ptp(x))
    vs = float(np.percentile(np.abs(v), 95))
    for effect, form in case.effects:
        if effect in SENSOR:
            continue
        e = np.zeros_like(x)
        if effect == "coulomb_friction":
            if form == "coulomb":
                e = amp * np.sign(v) * (np.abs(v) > 1e-6)
            elif form == "stribeck":
                e = amp * (1 + 0.8 * np.exp(-((v / (0.1 * vs)) ** 2))) * np.tanh(v / (1e-3 * vs))
            elif form == "lugre":
                e = _lugre(v, dt, amp, 1.5 * amp, 0.1 * vs, amp / (1e-4 * xr))
            else:
                e = amp * np.tanh(v / (0.03 * vs))
        elif effect == "hysteresis":
            if form == "bouc_wen":
                e = amp * _bouc_wen(x, rng.uniform(0.05, 0.15) * xr, rng.uniform(1, 2))
            else:
                radii = xr * np.array([0.03, 0.08, 0.2])
                w = rng.uniform(0.5, 1.5, 3)
                e = amp * (play_bank(x, radii) @ (w / radii)) / 3
        elif effect == "viscoelastic_relaxation":
            taus = [rng.uniform(0.1, 1.5)] if form == "zener" else [0.05, rng.uniform(0.5, 3)]
            if form == "powerlaw":
                e = powerlaw_state(x, rng.uniform(0.3, 0.7), 0.02, dt)
            else:
                e = np.sum([relaxation_state(x, tau, dt) for tau in taus], axis=0)
            e = amp * e / (np.std(e) or 1.0)
        elif effect == "nonlinear_stiffness":
            z = (x - np.mean(x)) / (xr / 2)
            if form == "cubic":
                e = z**3
            elif form == "hertz":
                e = np.maximum(x / xr, 0.0) ** 1.5
            else:
                e = np.exp(1.5 * z) - 1 - 1.5 * z
            e = e - np.polyval(np.polyfit(x, e, 1), x)  # keep the linear part in k
            e = 2 * amp * e / (np.std(e) or 1.0)
        elif effect == "backlash":
            # The spring is driven through a linkage with play (±4 % of the stroke): it
            # sees the play operator of x, held where the gap left it.
            r = 0.04 * xr
            e = -k * play_bank(x, np.array([r]))[:, 0]
        elif effect == "dead_zone":
            # A centring spring with clearance (±8 % of the stroke about the middle).
            r = 0.08 * xr
            e = -k * np.clip(x - 0.5 * (np.min(x) + np.max(x)), -r, r)
        elif effect == "parameter_error":
            continue
        f = f + e * gate
    y = f.copy()
    for effect, form in case.effects:
        if effect == "sensor_lag":
            tau = rng.uniform(0.01, 0.04)
            if form == "first_order":
                y = lowpass(y, tau, dt)
            elif form == "delay":
                y = delay(y, round(tau / dt))
            else:
                y = lowpass(lowpass(y, tau / 2, dt), tau / 2, dt)
        elif effect == "sensor_drift":
            T = t[-1]
            if form == "linear":
                d = 0.8 * scale * (t / T)
            elif form == "exp":
                d = 0.8 * scale * (1 - np.exp(-t / (0.3 * T)))
            else:
                d = 0.3 * (t / T) * (y - np.mean(y))
            if case.where == "late":
                d = np.maximum(t - 0.6 * T, 0) / (0.4 * T) * 0.8 * scale
            y = y + d
        elif effect == "saturation":
            hi = float(np.percentile(y, rng.uniform(80, 92)))
            lo = float(np.percentile(y, rng.uniform(5, 15))) if form == "both" else -np.inf
            if form == "soft":
                width = 0.03 * float(np.ptp(y))
                y = hi - width * np.logaddexp(0.0, (hi - y) / width)
            else:
                y = np.clip(y, lo, hi)
        elif effect == "parameter_error":
            if form == "spring":
                nominal = f"lumped:mass,damper,spring={k * rng.choice([0.7, 1.3]):.6g},offset"
            else:
                nominal = (f"lumped:mass={m * 1.4:.6g},damper={c * 0.6:.6g},spring,offset")
            active |= np.ones_like(x, dtype=bool)
    active |= _visible(y - f0, np.column_stack([a, v, x, np.ones_like(x)]), gate, fs)
    y = y + rng.normal(0, 0.01 * scale, len(y))
    xm = np.round((x + rng.normal(0, 2e-6, len(x))) / 1e-6) * 1e-6
    frame = pd.DataFrame({"t": t, "x": xm, "force": y, "source": "simulated"})
    return Synthetic(frame=frame, nominal=nominal, active=active)
