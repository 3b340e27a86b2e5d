"""Signal operators: smooth derivatives and the memory operators the effect banks are built on.

All operators run over one recording at a time (their state starts at rest at the first
sample), are causal unless said otherwise, and return float64 arrays of the input's length.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import fftconvolve, lfilter, savgol_filter

F64 = NDArray[np.float64]

#: Candidate Savitzky–Golay window durations, in samples; the nominal fit picks one.
SG_WINDOWS = (7, 11, 15, 21, 31, 45, 61)


def savgol_derivatives(x: F64, dt: float, window: int, order: int = 3) -> tuple[F64, F64, F64]:
    """Return the smoothed signal, its first and its second derivative (Savitzky–Golay)."""
    n = len(x)
    window = min(window, n - (1 - n % 2))
    if window % 2 == 0:
        window -= 1
    order = min(order, window - 1)
    # mode="interp" fits the last polynomial at the edges instead of padding with zeros.
    xs = savgol_filter(x, window, order, deriv=0, mode="interp")
    v = savgol_filter(x, window, order, deriv=1, delta=dt, mode="interp")
    a = savgol_filter(x, window, order, deriv=2, delta=dt, mode="interp")
    return xs, v, a


def lowpass(x: F64, tau: float, dt: float) -> F64:
    """Return x through a first-order lag τ (exact step-invariant discretisation, unit DC gain)."""
    if tau <= 0:
        return x.astype(np.float64, copy=True)
    e = float(np.exp(-dt / tau))
    # Works along axis 0 for (N,) and (N, p) alike; the state starts at rest at x[0].
    y, _ = lfilter([1.0 - e], [1.0, -e], x, axis=0, zi=e * x[:1])
    return np.asarray(y, dtype=np.float64)


def relaxation_state(x: F64, tau: float, dt: float) -> F64:
    """Return the Maxwell-branch state q with q̇ = ẋ − q/τ (unit stiffness), q = 0 at start.

    Uses the exact recursive update of a Prony term driven by the increments of x.
    """
    e = float(np.exp(-dt / tau))
    dx = np.diff(x, prepend=x[0])
    gain = (tau / dt) * (1.0 - e)
    y = lfilter([gain], [1.0, -e], dx)
    return np.asarray(y, dtype=np.float64)


def powerlaw_state(x: F64, alpha: float, t0: float, dt: float) -> F64:
    """Return the fading-memory response Σ (1 + (t−s)/t0)^−α Δx(s) (power-law relaxation)."""
    n = len(x)
    kernel = (1.0 + np.arange(n) * dt / t0) ** (-alpha)
    dx = np.diff(x, prepend=x[0])
    # The kernel never decays to 0, so subtract its tail value: what stays is the fading part.
    kernel = kernel - kernel[-1]
    return np.asarray(fftconvolve(dx, kernel)[:n], dtype=np.float64)


def play_bank(x: F64, radii: F64) -> F64:
    """Return the stop-operator outputs x − P_r[x] for each radius, shape (N, R), in [−r, r]."""
    radii = np.asarray(radii, dtype=np.float64)
    xs = x.tolist()
    out = np.empty((len(x), len(radii)))
    for j, r in enumerate(radii.tolist()):
        # A scalar loop: the play operator is a running clip that numpy cannot vectorise,
        # and plain floats are ~10x faster here than per-sample numpy calls.
        p = xs[0]
        col = [0.0] * len(xs)
        for i, xi in enumerate(xs):
            if p < xi - r:
                p = xi - r
            elif p > xi + r:
                p = xi + r
            col[i] = xi - p
        out[:, j] = col
    return out


def delay(x: F64, samples: int) -> F64:
    """Return x delayed by a whole number of samples, holding the first value."""
    if samples <= 0:
        return x.astype(np.float64, copy=True)
    head = np.repeat(x[:1], samples, axis=0)
    return np.concatenate([head, x[:-samples]], axis=0)


def log_grid(lo: float, hi: float, n: int) -> F64:
    """Return n log-spaced values from lo to hi."""
    return np.geomspace(lo, hi, n)


def spectral_filter(x: F64, dt: float, cutoff: float, deriv: int = 0) -> F64:
    """Return the k-th derivative of x through a smooth low-pass L(f) = 1/(1 + (f/fc)^8).

    The state-variable-filter idea (Young; Garnier & Wang, *Identification of
    Continuous-time Models from Sampled Data*): the same filter applied to both sides of
    the model equation keeps it exact, while the k-th derivative of the filtered signal is
    computed in the frequency domain without the attenuation that smoothing a derivative
    brings in band. The signal is mirrored first, so its periodic extension is continuous
    (hand-written: scipy has no mirrored spectral derivative). Works along axis 0.
    """
    n = len(x)
    xe = np.concatenate([x, x[::-1]], axis=0)
    spec = np.fft.rfft(xe, axis=0)
    f = np.fft.rfftfreq(2 * n, dt)
    gain = (1.0 / (1.0 + (f / cutoff) ** 8)) * (2j * np.pi * f) ** deriv
    if spec.ndim == 2:
        gain = gain[:, None]
    return np.asarray(np.fft.irfft(spec * gain, 2 * n, axis=0)[:n], dtype=np.float64)
