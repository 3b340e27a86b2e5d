"""How the FSR is seated and read, beyond its element: switches a simulator patch can add.

All off by default (the benchmark's trials do not change); each is a physical hypothesis
that `tipforce diagnose --nominal swab` can put into the replay when the recording
shows it (``physics/discrepancy/swab.py`` ``SIMULATOR_SWITCHES``):

* ``sponge_friction`` — dry friction between the foam's cells: the stress the embedded
  FSR carries is higher while the load rises than while it falls, u·(1 + μ·tanh(u̇/ε));
* ``sponge_loss`` — a rate-independent loss factor of the foam pad: the stress is
  (1 + η·z) times the elastic one, z ∈ [−1, 1] the normalised stop operator of the
  indentation of width ``fsr.loss_width`` (+1 while the pad is pressed further, −1 while
  it recovers), η = ``fsr.loss_factor``;
* ``sponge_yield`` — a Jenkins element in the foam pad (a spring in series with a Coulomb
  slider, in parallel with the elastic foam): an additive force of constant yield level
  ``fsr.yield_force`` N once the slider slips, F_y·z with z the stop operator of the
  indentation of width ``fsr.yield_width`` (the spring's deflection at yield, F_y/k);
* ``fsr_play`` — the FSR disc sits loose in its pocket: after a reversal of its load it
  follows only once a play of ±``fsr.play_load`` N is taken up (a play operator on the
  load; no load, no reading);
* ``fsr_turn_on`` — the element does not conduct below its actuation force
  (``fsr.turn_on`` N, datasheets: 0.1–0.2 N); above it, the load less that;
* ``fsr_drift`` — the readout's zero drifts, ``fsr.drift`` ADC per minute;
* ``fsr_saturation`` — the readout amplifier's rail below the ADC's full scale
  (``fsr.saturation`` ADC): a flat top.

The two foam loops act on the stress the embedded FSR carries, as ``sponge_friction``
does, and follow the indentation the robot imposes on the pad (the tip's commanded
penetration, as a loss factor or yield force is quoted against an imposed indentation),
not the sponge's own compression in the chain: that splits the indentation with the
bending stem and relaxes under a hold, and a loop written on the indentation cannot be
rebuilt from it. They do not feed back into the contact chain, so the wrist F/T does not
see them. (The chain's own ``sponge_hysteresis`` is a multiplicative loop of the sponge's
compression spread over three fixed widths, with no additive yield force.)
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


@njit
def _stop(x: np.ndarray, width: float) -> np.ndarray:
    """Return the normalised stop operator z ∈ [−1, 1] of a path x (z = 0 at the start).

    The elastic-plastic (Jenkins) element's state: z moves with x/width until it reaches
    ±1 (the slider slips) and leaves the bound at the first reversal.
    """
    out = np.empty(x.shape[0])
    z = 0.0
    for i in range(x.shape[0]):
        if i > 0:
            z = min(1.0, max(-1.0, z + (x[i] - x[i - 1]) / width))
        out[i] = z
    return out


def load_effects(load: F64, dt: float, p: RegimeParams, indentation: F64 | None = None) -> F64:
    """Return the load the FSR element carries after the foam's loops, play and turn-on.

    ``indentation`` is the pad's imposed indentation (m); the foam loops need it and are
    skipped without it (an FSR read from a load alone).
    """
    u = np.maximum(np.asarray(load, dtype=np.float64), 0.0)
    if indentation is not None and (p.enabled("sponge_loss") or p.enabled("sponge_yield")):
        x = np.ascontiguousarray(indentation, dtype=np.float64)
        touching = u > 0.0  # no contact, no stress on the FSR: the loops add nothing
        if p.enabled("sponge_loss"):
            u = u * (1.0 + p["fsr.loss_factor"] * _stop(x, p["fsr.loss_width"]))
        if p.enabled("sponge_yield"):
            # Foam cannot pull on the FSR: a slipping slider while the sponge recovers
            # lowers the stress to zero at most.
            u = np.where(touching, np.maximum(
                u + p["fsr.yield_force"] * _stop(x, p["fsr.yield_width"]), 0.0), u)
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
