"""The FSR embedded in the sponge, read in ADC counts (the label).

Per sample, from the tip's normal force F and the load-distribution factor η:

    u     = η · F                                  (load over the active area, N)
    G     = G0 · gain · (u / F0)^n                 (power-law conductance, ADC units)
    G_h   = G · (1 + h · (1 − s(u)) / 2)           (play hysteresis: unloading reads high)
    G_c   = G_h · (1 + c · log10(1 + t_load / t0)) (creep; t_load decays when unloaded)
    y     = LP_τ1[(1 − w)·G_c + w·LP_τ2[G_c]]      (fast lag + slow mechanical settling)
    ADC   = clip(round(y + noise), 0, adc_max)

G0 = ``fsr.adc_per_newton`` at F0 = 1 N (the paper's 1 N ≈ 120 ADC); ``gain`` is the part's
own repeatability times ``fsr.moisture`` (1 unless the ``latent_water`` latent moves it).
s(u) ∈ [−1, 1] is a normalised stop operator of width ``fsr.play_width``: rate-independent.
The linear lags run through ``scipy.signal.lfilter``; the history loop (play, creep clock)
is compiled.
Effect switches: ``fsr_hysteresis``, ``fsr_creep``, ``fsr_lag``, ``fsr_noise``,
``fsr_quantisation``; ``fsr_drying`` (off by default: the sensitivity falls as the trial
squeezes the sponge's water out, ``drying``); the seat and readout (off by default) in
``fsr_mount.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from physics.contact._jit import njit
from physics.interfaces import ContactResult
from physics.params import RegimeParams
from physics.sensors.fsr_mount import load_effects, reading_effects

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class FsrParams:
    """Parameters of the FSR and its readout, with the effect switches applied."""

    adc_per_newton: float
    exponent: float
    gain: float
    hysteresis: float
    play_width: float  # N
    creep: float
    creep_t0: float  # s
    creep_recovery: float  # s
    load_threshold: float  # N
    lag: float  # s, 0 = none
    settle_tau: float  # s
    settle_weight: float  # 0 = no settling part
    noise: float  # ADC rms
    quantise: bool
    adc_max: float

    @classmethod
    def from_params(cls, p: RegimeParams) -> FsrParams:
        """Read the ``fsr.*`` parameters and apply the FSR effect switches."""
        lag = p.enabled("fsr_lag")
        return cls(
            adc_per_newton=p["fsr.adc_per_newton"],
            exponent=p["fsr.exponent"],
            gain=p["fsr.gain"] * p["fsr.moisture"],
            hysteresis=p["fsr.hysteresis"] if p.enabled("fsr_hysteresis") else 0.0,
            play_width=p["fsr.play_width"],
            creep=p["fsr.creep"] if p.enabled("fsr_creep") else 0.0,
            creep_t0=p["fsr.creep_t0"],
            creep_recovery=p["fsr.creep_recovery"],
            load_threshold=p["fsr.load_threshold"],
            lag=p["fsr.lag"] if lag else 0.0,
            settle_tau=p["fsr.settle_tau"],
            settle_weight=p["fsr.settle_weight"] if lag else 0.0,
            noise=p["fsr.noise"] if p.enabled("fsr_noise") else 0.0,
            quantise=p.enabled("fsr_quantisation"),
            adc_max=p["fsr.adc_max"],
        )


@njit
def _static(u: np.ndarray, dt: float, g0: float, n_exp: float, hyst: float, width: float,
            creep: float, t0: float, recovery: float, threshold: float) -> np.ndarray:
    """Return the conductance (ADC units) before the lags: power law, hysteresis, creep."""
    out = np.zeros(u.shape[0])
    stop = 0.0
    u_prev = 0.0
    t_load = 0.0
    decay = math.exp(-dt / recovery)
    for i in range(u.shape[0]):
        ui = max(u[i], 0.0)
        stop = min(1.0, max(-1.0, stop + (ui - u_prev) / width))
        u_prev = ui
        if ui > threshold:
            t_load += dt
        else:
            t_load *= decay
        g = g0 * ui ** n_exp if ui > 0.0 else 0.0
        g *= 1.0 + hyst * 0.5 * (1.0 - stop)
        g *= 1.0 + creep * math.log10(1.0 + t_load / t0)
        out[i] = g
    return out


def _lowpass(x: F64, tau: float, dt: float) -> F64:
    """Return x through the exact discrete first-order lag of time constant tau."""
    if tau <= 0.0:
        return x
    a = math.exp(-dt / tau)
    y, _ = lfilter([1.0 - a], [1.0, -a], x, zi=[a * x[0]])
    return np.asarray(y)


def conductance(load: F64, dt: float, fsr: FsrParams) -> F64:
    """Return the FSR reading in ADC units before noise and the ADC, for loads η·F (N)."""
    g = _static(np.ascontiguousarray(load, dtype=np.float64), dt,
                fsr.adc_per_newton * fsr.gain, fsr.exponent, fsr.hysteresis,
                fsr.play_width, fsr.creep, fsr.creep_t0, fsr.creep_recovery,
                fsr.load_threshold)
    if fsr.settle_weight > 0.0:
        g = (1.0 - fsr.settle_weight) * g + fsr.settle_weight * _lowpass(g, fsr.settle_tau, dt)
    return _lowpass(g, fsr.lag, dt)


def read_adc(reading: F64, fsr: FsrParams, rng: np.random.Generator) -> F64:
    """Add readout noise and apply the ADC (integer counts within 0..adc_max)."""
    noise = rng.standard_normal(reading.shape[0])  # drawn always: streams stay aligned
    y = reading + fsr.noise * noise
    if fsr.quantise:
        y = np.clip(np.round(y), 0.0, fsr.adc_max)
    return np.asarray(y, dtype=np.float64)


def sample_step(t: F64) -> float:
    """Return the (uniform) sample step of a time axis, s."""
    if t.shape[0] < 2:
        raise ValueError("the FSR needs at least two samples")
    dt = float(np.median(np.diff(t)))
    if dt <= 0.0:
        raise ValueError("the time axis must be increasing")
    return dt


def fsr_adc(*, t: F64, contact: ContactResult, params: RegimeParams,
            rng: np.random.Generator, indentation: F64 | None = None) -> F64:
    """Return the FSR's ADC counts (N,) for one trial's contact.

    ``indentation`` (the tip's commanded penetration, m) drives the foam-pad loops of
    ``fsr_mount.py`` (off by default); without it they are skipped.
    """
    fsr = FsrParams.from_params(params)
    dt = sample_step(t)
    load = np.asarray(contact.normal) * np.asarray(contact.load_distribution)
    # The seat's and foam's switches, all off by default.
    load = load_effects(load, dt, params, indentation)
    reading = conductance(load, dt, fsr)
    if params.enabled("fsr_drying"):
        reading = reading * drying(np.asarray(contact.normal), dt, params)
    return read_adc(reading_effects(reading, t, params), fsr, rng)


def drying(normal: F64, dt: float, params: RegimeParams) -> F64:
    """Return the FSR's sensitivity factor 1 − dry_loss · b(t) as the sponge is squeezed.

    b is the squeezed-out share of the sponge's water buffer, the chain's own law
    db = (1 − b)·F·dt / dose (``physics.contact.sponge``), solved in closed form on the
    tip's normal force: b = 1 − exp(−∫F dt / dose). It only grows within a trial, so the
    factor depends on the trial's whole loading history, not on its last window.
    """
    dose = np.cumsum(np.maximum(normal, 0.0)) * dt
    b = 1.0 - np.exp(-dose / params["sponge.squeeze_dose"])
    return np.asarray(1.0 - params["fsr.dry_loss"] * b)
