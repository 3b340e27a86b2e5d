"""The third suite's physics: drives, transmissions and a relaxation test, from first principles.

Written from the physics only, sharing no code with the engine (``signals.py``, the
effect library), ``synthetic.py`` or the second suite: each plant is integrated here on a
fine grid and only then sampled by ``suite3.py``.

- a two-mass drive (motor angle → load angle) whose shaft has play: the twist carries
  torque only beyond the gap, the load has inertia, viscous and dry friction (RK4);
- a cable transmission, quasi-static: a cable loop with slack and elastic stretch turns an
  output pulley held by bearing friction against a weak return spring (exact stick/slip);
- a single strain ramp and hold of an elastomer: equilibrium modulus plus Maxwell
  branches (exact exponential update) or a Nutting power-law modulus (convolution);
- a torque-mode drive fed forward from a planned trajectory, its amplifier limiting the
  current: inertia, viscous friction.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


# --- excitations ------------------------------------------------------------------------

def strokes(t: F64, rng: np.random.Generator, amplitude: float, freqs: tuple[float, ...]
            ) -> F64:
    """Sine strokes at each frequency in turn (whole cycles), joined at their turning points."""
    T = float(t[-1])
    share = T / len(freqs)
    x = np.zeros_like(t)
    for k, f in enumerate(freqs):
        cycles = max(int(share * f), 1)
        span = cycles / f
        a = amplitude * rng.uniform(0.7, 1.0)
        start = k * share
        inside = (t >= start) & (t < start + span)
        # 1 − cos: each segment starts and ends at rest at 0, so the joins are smooth.
        x[inside] = 0.5 * a * (1 - np.cos(2 * np.pi * f * (t[inside] - start)))
    return x


def ramp_then_hold(t: F64, start: float, rise: float, level: float) -> F64:
    """Strain 0 until `start`, a linear ramp over `rise` s to `level`, then held."""
    return np.asarray(level * np.clip((t - start) / rise, 0.0, 1.0), dtype=np.float64)


def moves(t: F64, rng: np.random.Generator, stroke: float, accel: tuple[float, float]) -> F64:
    """Point-to-point moves of growing acceleration (smooth 3-4-5 profiles) with dwells."""
    x = np.zeros_like(t)
    T = float(t[-1])
    n = 8
    level = 0.0
    for k in range(n):
        a = accel[0] * (accel[1] / accel[0]) ** (k / (n - 1))
        target = stroke * (1.0 if k % 2 == 0 else -1.0) * rng.uniform(0.6, 1.0)
        dist = abs(target - level)
        dur = float(np.sqrt(5.77 * dist / a))  # a 3-4-5 move's peak acceleration is 5.77 d/T²
        t0 = (k + 0.15) * T / n
        s = np.clip((t - t0) / dur, 0.0, 1.0)
        x = x + (target - level) * (10 * s**3 - 15 * s**4 + 6 * s**5)
        level = target
    return x


# --- plants -----------------------------------------------------------------------------

def gap(twist: F64 | float, half: float) -> F64:
    """Return the twist beyond a gap of ±half (zero inside it)."""
    d = np.asarray(twist, dtype=np.float64)
    return np.asarray(np.sign(d) * np.maximum(np.abs(d) - half, 0.0), dtype=np.float64)


def two_mass(t: F64, motor: F64, *, inertia: float, shaft: float, half_gap: float,
             viscous: float, dry: float) -> F64:
    """Return the load angle of a load driven through a shaft with play (RK4 on the grid)."""
    dt = float(t[1] - t[0])
    mot = motor.tolist()
    wm = np.gradient(motor, dt).tolist()
    last = len(mot) - 1
    damp = 0.05 * math.sqrt(shaft * inertia)  # a little damping in the engaged shaft
    eps = 1e-3

    def accel(i: int, frac: float, th: float, om: float) -> float:
        j = min(i + 1, last)
        d = mot[i] + frac * (mot[j] - mot[i]) - th
        if abs(d) > half_gap:
            w = wm[i] + frac * (wm[j] - wm[i])
            torque = shaft * (d - math.copysign(half_gap, d)) + damp * (w - om)
        else:
            torque = 0.0
        return float((torque - viscous * om - dry * math.tanh(om / eps)) / inertia)

    theta, omega = mot[0], 0.0
    out = np.empty_like(t)
    for i in range(len(mot)):
        out[i] = theta
        k1v, k1x = accel(i, 0.0, theta, omega), omega
        k2x = omega + 0.5 * dt * k1v
        k2v = accel(i, 0.5, theta + 0.5 * dt * k1x, k2x)
        k3x = omega + 0.5 * dt * k2v
        k3v = accel(i, 0.5, theta + 0.5 * dt * k2x, k3x)
        k4x = omega + dt * k3v
        k4v = accel(i, 1.0, theta + dt * k3x, k4x)
        theta += dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        omega += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return out


def cable(inp: F64, *, slack: float, stretch: float, bearing: float, spring: float) -> F64:
    """Return the output angle of a cable loop with slack, quasi-statically (stick or slip).

    Cable torque kc·gap(θi − θo, slack) against the return spring kL·θo: the output sticks
    while their difference is within the bearing's friction ±Tf, and otherwise slides to
    the edge of that band (solved exactly, linear on each side of the slack).
    """
    out = np.empty_like(inp)
    th = 0.0
    kc, kl, tf = stretch, spring, bearing
    for i, x in enumerate(inp):
        net = kc * float(gap(x - th, slack)) - kl * th
        if net > tf:  # slides forward: kc·(x − slack − θ) − kL·θ = Tf
            th = (kc * (x - slack) - tf) / (kc + kl)
        elif net < -tf:  # slides back: kc·(x + slack − θ) − kL·θ = −Tf
            th = (kc * (x + slack) + tf) / (kc + kl)
        out[i] = th
    return out


def maxwell(strain: F64, dt: float, moduli: list[float], taus: list[float]) -> F64:
    """Return Σ kᵢ·σᵢ with σ̇ᵢ = ε̇ − σᵢ/τᵢ (exact for a strain linear over each step)."""
    rate = np.diff(strain, prepend=strain[0]) / dt
    total = np.zeros_like(strain)
    for k, tau in zip(moduli, taus, strict=True):
        e = float(np.exp(-dt / tau))
        s = 0.0
        for i in range(len(strain)):
            s = e * s + rate[i] * tau * (1 - e)
            total[i] += k * s
    return total


def nutting(strain: F64, dt: float, modulus: float, alpha: float, t0: float) -> F64:
    """Return ∫ G(t − s) dε(s) for G(t) = modulus·(1 + t/t0)^(−α) (direct sum)."""
    n = len(strain)
    inc = np.diff(strain, prepend=strain[0])
    lag = np.arange(n) * dt
    out = np.zeros(n)
    for i in np.flatnonzero(inc):
        out[i:] += inc[i] * modulus * (1 + lag[: n - i] / t0) ** (-alpha)
    return out


def torque_drive(t: F64, ref: F64, *, inertia: float, viscous: float, kt: float,
                 limit: float) -> tuple[F64, F64]:
    """Return the motor angle and current of a torque-mode drive fed forward from `ref`.

    The current command is what the planned trajectory needs, (J·θ̈ + c·θ̇)/kt; the
    amplifier limits it to ±limit, and the motor moves with the current it got.
    """
    dt = float(t[1] - t[0])
    w = np.gradient(ref, dt)
    command = (inertia * np.gradient(w, dt) + viscous * w) / kt
    current = np.clip(command, -limit, limit)
    th, om = float(ref[0]), 0.0
    angle = np.empty_like(t)
    for i in range(len(t)):
        angle[i] = th
        # Semi-implicit Euler: the velocity first, then the angle with the new velocity.
        om += dt * (kt * float(current[i]) - viscous * om) / inertia
        th += dt * om
    return angle, np.asarray(current, dtype=np.float64)
