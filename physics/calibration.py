"""FSR calibration: simulated texture-analyser presses of the wet FSR, 5th-order ADC → N.

Protocol (after the paper: wet sponge, texture analyser, 0–5 N): the tool is held upright
on the analyser's flat rigid platen and pressed ``calibration.presses`` times from 0 to
``calibration.max_force`` at ``calibration.rate`` N/s, held ``calibration.hold`` s and
released. The analyser's load cell (noise ``calibration.reference_noise``) gives the
reference; the FSR model of :mod:`physics.sensors.fsr` gives the ADC counts, with the load
distribution of an upright tool on a rigid platen. A 5th-order polynomial ADC → N is fitted
on the loading strokes (what a compression test records) and its RMSE reported there
(``rmse_n``; the paper's is < 0.08 N); ``rmse_cycle_n`` is the RMSE over the whole
cycles — holds and unloading included — where hysteresis, creep and lag show.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from physics.contact.distribution import DistributionParams, load_distribution
from physics.contact.sponge import SpongeParams
from physics.params import RegimeParams
from physics.sensors.fsr import FsrParams, conductance, read_adc
from physics.trial import SAMPLE_RATE_HZ

F64 = NDArray[np.float64]
DEGREE = 5
REST_S = 2.0  # unloaded rest between presses
CONTACT_N = 0.05  # below this reference load a sample is not part of a press


@dataclass
class Calibration:
    """A fitted ADC → N polynomial (numpy.polyfit order: highest power first)."""

    coeffs: F64
    rmse_n: float  # on the loading strokes it was fitted on
    rmse_cycle_n: float  # over whole press cycles (holds, unloading)
    adc_max: float  # largest ADC count seen in calibration: the fitted range's end
    n_points: int
    extra: dict[str, float] = field(default_factory=dict)

    def to_newton(self, adc: NDArray[np.floating[Any]] | float) -> F64:
        """Convert ADC counts to N; beyond the calibrated range extend the end slope linearly."""
        x = np.clip(np.asarray(adc, dtype=np.float64), 0.0, None)
        inside = np.polyval(self.coeffs, np.minimum(x, self.adc_max))
        slope = np.polyval(np.polyder(self.coeffs), self.adc_max)
        return np.asarray(inside + slope * np.maximum(x - self.adc_max, 0.0))

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready description for trial and dataset metadata."""
        return {
            "degree": DEGREE,
            "coeffs": [float(c) for c in self.coeffs],
            "rmse_n": float(self.rmse_n),
            "rmse_cycle_n": float(self.rmse_cycle_n),
            "adc_max": float(self.adc_max),
            "n_points": int(self.n_points),
            "protocol": "simulated texture-analyser presses, wet FSR, 0-5 N",
            **{k: float(v) for k, v in self.extra.items()},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Calibration:
        """Rebuild a calibration written by :meth:`to_dict`."""
        return cls(coeffs=np.asarray(data["coeffs"], dtype=np.float64),
                   rmse_n=float(data["rmse_n"]), rmse_cycle_n=float(data["rmse_cycle_n"]),
                   adc_max=float(data["adc_max"]), n_points=int(data["n_points"]))


def press_profile(params: RegimeParams) -> tuple[F64, F64, NDArray[np.bool_]]:
    """Return (t, reference load in N, loading-stroke mask) of the calibration presses."""
    top, rate, hold = (params["calibration.max_force"], params["calibration.rate"],
                       params["calibration.hold"])
    if top <= 0 or rate <= 0:
        raise ValueError("calibration.max_force and calibration.rate must be > 0")
    ramp = top / rate
    cycle = REST_S + 2.0 * ramp + hold
    presses = max(int(params["calibration.presses"]), 1)
    t = np.arange(round(presses * cycle * SAMPLE_RATE_HZ)) / SAMPLE_RATE_HZ
    tc = t % cycle - REST_S
    load = np.where(tc < 0.0, 0.0, np.clip(tc, 0.0, ramp) * rate)
    down = np.clip(tc - ramp - hold, 0.0, ramp) * rate
    load = np.where(tc > ramp + hold, top - down, load)
    loading = (tc > 0.0) & (tc < ramp)
    return t, np.asarray(load), loading


def _platen_eta(load: F64, params: RegimeParams) -> F64:
    """Return η for the upright tool on the analyser's flat rigid platen."""
    sponge = SpongeParams.from_params(params)
    k = sponge.k1 * (1.0 + sponge.hysteresis)
    # Compression from the sponge's elastic law (the cubic term matters near 5 N).
    x = load / k
    for _ in range(20):  # fixed point on x = F / (k1 + k2·x + k3·x²)·(1 + h)
        x = load / (k * (1.0 + (sponge.k2 * x + sponge.k3 * x * x) / sponge.k1))
    zero = np.zeros_like(load)
    return load_distribution(effective_tilt=zero, heading=zero,
                             friction=np.zeros((load.size, 2)), normal=load,
                             strain=x / sponge.thickness, shift=0.0,
                             dist=DistributionParams.from_params(params))


def fit_calibration(params: RegimeParams, rng: np.random.Generator) -> Calibration:
    """Fit the 5th-order ADC → N polynomial on simulated presses of the wet FSR.

    Pass the regime's parameters *before* per-trial draws: a calibration is done once,
    on the bench, not per trial.
    """
    fsr = FsrParams.from_params(params)
    _, load, loading = press_profile(params)
    dt = 1.0 / SAMPLE_RATE_HZ
    adc = read_adc(conductance(_platen_eta(load, params) * load, dt, fsr), fsr, rng)
    reference = load + params["calibration.reference_noise"] * rng.standard_normal(load.size)
    fit = loading & (load > CONTACT_N)
    if np.count_nonzero(fit) < 10 * (DEGREE + 1):
        raise ValueError("too few calibration samples: raise calibration.presses or lower "
                         "calibration.rate")
    coeffs = np.polyfit(adc[fit], reference[fit], DEGREE)
    resid = np.polyval(coeffs, adc[fit]) - reference[fit]
    cycle = load > CONTACT_N
    resid_cycle = np.polyval(coeffs, adc[cycle]) - reference[cycle]
    adc_top = float(adc[fit].max())
    return Calibration(
        coeffs=np.asarray(coeffs), rmse_n=float(np.sqrt(np.mean(resid ** 2))),
        rmse_cycle_n=float(np.sqrt(np.mean(resid_cycle ** 2))), adc_max=adc_top,
        n_points=int(np.count_nonzero(fit)),
        extra={"adc_at_1n": float(np.interp(1.0, load[fit], adc[fit])),
               "adc_at_5n": adc_top},
    )
