"""How the FSR is seated and read, beyond its element: switches a simulator patch can add.

All off by default (the benchmark's trials do not change); each is a physical hypothesis
that `tipforce diagnose --nominal swab` can put into the replay when the recording
shows it (``physics/discrepancy/swab.py`` ``SIMULATOR_SWITCHES``):

* ``sponge_friction`` — dry friction between the foam's cells: the stress the embedded
  FSR carries is higher while the load rises than while it falls, u·(1 + μ·tanh(u̇/ε));
* ``fsr_play`` — the FSR disc sits loose in its pocket: after a reversal of its load it
  follows only once a play of ±``fsr.play_load`` N is taken up (a play operator on the
  load; no load, no reading);
* ``fsr_turn_on`` — the element does not conduct below its actuation force
  (``fsr.turn_on`` N, datasheets: 0.1–0.2 N); above it, the load less that;
* ``fsr_drift`` — the readout's zero drifts, ``fsr.drift`` ADC per minute;
* ``fsr_saturation`` — the readout amplifier's rail below the ADC's full scale
  (``fsr.saturation`` ADC): a flat top.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from physics.contact._jit import njit
from physics.params import RegimeParams

F64 = NDArray[np.float64]


@njit
def _play(u: np.ndarray, half: float) -> np.ndarray:
    """Return the play operator of a non-negative load (zero load reads zero)."""
    out = np.zeros(u.shape[0])
    p = 0.0
    for i in range(u.shape[0]):
        ui = u[i]
        if ui - half > p:
            p = ui - half
        elif ui + half < p:
            p = ui + half
        out[i] = 0.0 if ui <= 0.0 else max(p, 0.0)
    return out


def load_effects(load: F64, dt: float, p: RegimeParams) -> F64:
    """Return the load the FSR element carries after friction, play and its turn-on force."""
    u = np.maximum(np.asarray(load, dtype=np.float64), 0.0)
    if p.enabled("sponge_friction"):
        rate = np.gradient(u, dt)
        u = u * (1.0 + p["fsr.internal_friction"] * np.tanh(rate / p["fsr.friction_rate"]))
    if p.enabled("fsr_play"):
        u = _play(np.ascontiguousarray(u), p["fsr.play_load"])
    if p.enabled("fsr_turn_on"):
        u = np.maximum(u - p["fsr.turn_on"], 0.0)
    return np.asarray(u, dtype=np.float64)


def reading_effects(reading: F64, t: F64, p: RegimeParams) -> F64:
    """Return the reading after the readout's zero drift and its amplifier rail."""
    y = np.asarray(reading, dtype=np.float64)
    if p.enabled("fsr_drift"):
        y = y + p["fsr.drift"] * (t - t[0]) / 60.0
    if p.enabled("fsr_saturation"):
        y = np.minimum(y, p["fsr.saturation"])
    return y
