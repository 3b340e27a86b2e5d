"""The second suite's physics: excitations and plants integrated on a fine time grid.

Written from the physics, sharing no code with ``synthetic.py`` or with the engine's
operators (``signals.py``): strain paths and force signals, Prony and power-law
relaxation, Bouc-Wen hysteresis, a (hardening) oscillator through ``solve_ivp`` and an
exactly integrated first-order sensor lag. ``suite2.py`` builds its cases from these.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.signal import fftconvolve

F64 = NDArray[np.float64]


# --- excitations on the fine grid -------------------------------------------------------

def _smooth_steps(t: F64, times: list[float], levels: list[float], rise: float) -> F64:
    """Return a path that moves between levels at the given times with C¹ ramps of `rise` s."""
    x = np.full_like(t, levels[0])
    for k in range(1, len(levels)):
        s = np.clip((t - times[k - 1]) / rise, 0.0, 1.0)
        x = x + (levels[k] - levels[k - 1]) * (3 * s**2 - 2 * s**3)
    return x


def ramp_hold(t: F64, rng: np.random.Generator, T: float, lead: float = 0.06) -> F64:
    """A quiet lead-in (share `lead` of the record), a ramp over ~2 % of it, a long hold."""
    start = rng.uniform(0.7, 1.3) * lead * T
    rise = rng.uniform(0.01, 0.03) * T
    return _smooth_steps(t, [start], [0.0, rng.uniform(0.8, 1.2) * 1e-2], rise)


def step_train(t: F64, rng: np.random.Generator, T: float) -> F64:
    """Strain steps up and down (random levels) with holds of random length."""
    n_steps = int(rng.integers(5, 9))
    edges = np.sort(rng.uniform(0.05, 0.92, n_steps)) * T
    levels = [0.0, *list(rng.uniform(0.1, 1.0, n_steps) * 0.01)]
    return _smooth_steps(t, list(edges), levels, rise=0.004 * T)


def multisine(t: F64, rng: np.random.Generator, f_lo: float, f_hi: float, T: float) -> F64:
    """A random-phase multisine with flat amplitude between f_lo and f_hi (unit std)."""
    df = 1.0 / T
    freqs = np.arange(max(f_lo, df), f_hi, df * max(1, int((f_hi - f_lo) / df / 400)))
    ph = rng.uniform(0, 2 * np.pi, len(freqs))
    u = np.zeros_like(t)
    for f, p in zip(freqs, ph, strict=True):
        u += np.cos(2 * np.pi * f * t + p)
    return u / (np.std(u) or 1.0)


def sweep(t: F64, f0: float, f1: float, T: float) -> F64:
    """A logarithmic sine sweep from f0 to f1 with faded ends (unit amplitude)."""
    k = np.log(f1 / f0) / T
    phase = 2 * np.pi * f0 * (np.exp(k * t) - 1) / k
    fade = np.clip(np.minimum(t, T - t) / (0.05 * T), 0, 1)
    return np.asarray(np.sin(phase) * fade, dtype=np.float64)


def band_noise(t: F64, rng: np.random.Generator, f_hi: float) -> F64:
    """White noise low-passed (brick-wall, in the frequency domain) to f_hi, unit std."""
    n = len(t)
    spec = np.fft.rfft(rng.normal(size=n))
    f = np.fft.rfftfreq(n, t[1] - t[0])
    spec[f > f_hi] = 0.0
    u = np.fft.irfft(spec, n)
    return u / (np.std(u) or 1.0)


# --- plants -------------------------------------------------------------------------------

def prony_stress(x: F64, dt: float, moduli: list[float], taus: list[float]) -> F64:
    """Return Σ kᵢ qᵢ with q̇ᵢ = ẋ − qᵢ/τᵢ, integrated exactly for piecewise-linear x."""
    out = np.zeros_like(x)
    v = np.diff(x) / dt
    for k, tau in zip(moduli, taus, strict=True):
        e = np.exp(-dt / tau)
        q = np.zeros_like(x)
        # Exact solution over a step with constant ẋ = v: q⁺ = e·q + v·τ·(1 − e).
        drive = v * tau * (1 - e)
        acc = 0.0
        for i in range(1, len(x)):
            acc = e * acc + drive[i - 1]
            q[i] = acc
        out += k * q
    return out


def powerlaw_stress(x: F64, dt: float, k1: float, alpha: float, t0: float) -> F64:
    """Return ∫ k1·(1 + (t−s)/t0)^(−α) dx(s): a power-law relaxation modulus (Nutting)."""
    n = len(x)
    kern = k1 * (1 + np.arange(n) * dt / t0) ** (-alpha)
    return np.asarray(fftconvolve(np.diff(x, prepend=x[0]), kern)[:n])


def bouc_wen(x: F64, A: float, beta: float, gamma: float, n_exp: float) -> F64:
    """Return z of ż = Aẋ − β|ẋ||z|^(n−1)z − γẋ|z|^n, integrated by substeps of Δx."""
    z = np.zeros_like(x)
    zi = 0.0
    for i in range(1, len(x)):
        dx = x[i] - x[i - 1]
        for _ in range(4):
            h = dx / 4
            zi += A * h - beta * abs(h) * abs(zi) ** (n_exp - 1) * zi - gamma * h * abs(zi) ** n_exp
        z[i] = zi
    return z


def oscillator(t: F64, force: F64, m: float, c: float, k: float,
               k3: float = 0.0) -> tuple[F64, F64]:
    """Integrate m·ẍ + c·ẋ + k·x + k3·x³ = F(t) (F piecewise linear); return x and ẍ."""
    dt = t[1] - t[0]

    def rhs(s: float, y: F64) -> list[float]:
        i = min(int(s / dt), len(t) - 2)
        f = force[i] + (s - t[i]) / dt * (force[i + 1] - force[i])
        return [y[1], (f - c * y[1] - k * y[0] - k3 * y[0] ** 3) / m]

    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-7, atol=1e-12,
                    max_step=4 * dt)
    x = sol.y[0]
    acc = (force - c * sol.y[1] - k * x - k3 * x**3) / m
    return x, acc



def linkage_play(x: F64, half: float) -> F64:
    """Return where a follower driven through a gap of ±half stands (it stays put inside)."""
    out = np.empty_like(x)
    pos = float(x[0])
    for i, xi in enumerate(x):
        if xi - pos > half:
            pos = xi - half
        elif pos - xi > half:
            pos = xi + half
        out[i] = pos
    return out


# --- sensors ------------------------------------------------------------------------------

def _lowpass_exact(y: F64, tau: float, dt: float) -> F64:
    """First-order sensor lag integrated exactly for piecewise-linear input."""
    out = np.empty_like(y)
    e = np.exp(-dt / tau)
    b = tau / dt * (1 - e)
    acc = y[0]
    out[0] = acc
    for i in range(1, len(y)):
        # y_out⁺ = e·y_out + (1−e)·u_i + (u_{i+1} − u_i)·(1 − b) for a linear ramp of u.
        acc = e * acc + (1 - e) * y[i - 1] + (y[i] - y[i - 1]) * (1 - b)
        out[i] = acc
    return out
