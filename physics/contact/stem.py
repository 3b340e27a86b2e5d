"""Bending of the tilted stem: a cantilever of effective tip lateral stiffness k = 3EI/L³.

Axial stiffness is irrelevant; what the chain sees is bending. With the tool axis u (tip →
flange) at ``tilt`` θ from the normal, a normal tip force F_N has the component F_N·sin θ
across the stem; the tip deflects by δ⊥ = F_N·sin θ / k across the stem, of which
δ⊥·sin θ lies along the normal. So the stem adds sin²θ / k of normal compliance in series
with the sponge (0 when the tool is upright), and the tip end rotates by 1.5·δ⊥/L, which
tilts the sponge face further and moves the load toward its edge (see ``distribution``).

Hard PP, the standard 3M stick and soft TPU differ only in k (TPU is 30–100× softer) and in
TPU's viscoelasticity: one Prony term (τ 0.5–2 s) relaxing a fraction of the bending
force, which is what gives its 10–20 % loop loss.

While the sponge slides, the tip mass (sponge + the stem's effective mass) hangs between
the friction at the surface and the stem's in-plane spring, so the flange feels friction
through a second-order low-pass at ω = √(k_t / m) (≈ 17 Hz soft, 38 Hz standard, 59 Hz
hard): softer stems low-pass and delay what the wrist sees. Normally the tip is held by
the stiff sponge (≈ 100 Hz): that direction passes unfiltered. Effect switches:
``stem_bending`` (off: rigid stem), ``stem_viscoelastic`` (off: elastic stem),
``stem_dynamics`` (off: the flange feels the tip force at once).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import bilinear, lfilter, lfilter_zi

from physics.contact.element import element_vector
from physics.params import RegimeParams

F64 = NDArray[np.float64]
BEND_ROTATION = 1.5  # tip slope / (tip deflection / length) of an end-loaded cantilever


@dataclass(frozen=True)
class StemParams:
    """Parameters of the stem for one trial, with its effect switches applied."""

    k_lat: float  # N/m, effective tip lateral stiffness (3EI/L³)
    bend_length: float  # m, free bending length
    relax: float  # fraction of the bending force that relaxes (TPU)
    tau: float  # s
    bending: bool  # False: rigid stem
    tip_mass: float  # kg, 0 = no stem dynamics
    damping_ratio: float

    @classmethod
    def from_params(cls, p: RegimeParams) -> StemParams:
        """Read the ``tool.*`` stem parameters and apply the stem effect switches."""
        return cls(
            k_lat=p["tool.k_lat"],
            bend_length=p["tool.bend_length"],
            relax=p["tool.relax"] if p.enabled("stem_viscoelastic") else 0.0,
            tau=p["tool.tau"],
            bending=p.enabled("stem_bending"),
            tip_mass=p["tool.tip_mass"] if p.enabled("stem_dynamics") else 0.0,
            damping_ratio=p["tool.damping_ratio"],
        )

    def element(self) -> np.ndarray:
        """Return the compiled-chain parameter vector (lateral deflection ↔ lateral force)."""
        return element_vector(a1=self.k_lat, relax=(self.relax, 0.0), tau=(self.tau, 1.0))

    def normal_compliance(self, tilt: float, *, relaxed: bool = False) -> float:
        """Return the quasi-static normal compliance sin²θ / k of the tilted stem, m/N."""
        if not self.bending:
            return 0.0
        remain = 1.0 - self.relax if relaxed else 1.0
        return float(np.sin(tilt) ** 2 / (self.k_lat * remain))

    def tangential_compliance(self, tilt: F64) -> F64:
        """Return the in-plane tip compliance, averaged over directions, m/N."""
        if not self.bending:
            return np.zeros_like(tilt)
        # Across the lean plane the full 1/k acts; along the lean only cos²θ/k of it.
        return np.asarray((1.0 + np.cos(tilt) ** 2) / (2.0 * self.k_lat))


def tool_axis(tilt: F64, heading: F64) -> F64:
    """Return the unit tool axis u (tip → flange) in S, (N, 3)."""
    st = np.sin(tilt)
    return np.column_stack([st * np.cos(heading), st * np.sin(heading), np.cos(tilt)])


def deflection(force: F64, normal_deflection: F64, axis: F64, stem: StemParams) -> F64:
    """Return the tip deflection (N, 3) in S: in-plane from the full force, z from the chain."""
    if not stem.bending:
        return np.zeros_like(force)
    along = np.einsum("ni,ni->n", force, axis)
    perp = force - along[:, None] * axis  # the part of the force that bends the stem
    out = perp / stem.k_lat
    out[:, 2] = normal_deflection  # the chain's value, viscoelastic state included
    return np.asarray(out)


def bend_rotation(lateral_deflection: F64, stem: StemParams, limit: float) -> F64:
    """Return the tip-end rotation (rad) of the bent stem, capped at ``limit``."""
    if not stem.bending:
        return np.zeros_like(lateral_deflection)
    return np.minimum(BEND_ROTATION * np.abs(lateral_deflection) / stem.bend_length, limit)


def flange_force(force: F64, tilt: F64, stem: StemParams, dt: float) -> F64:
    """Return the force (N, 3) the stem passes to the flange: in-plane through the tip mass."""
    if not stem.bending or stem.tip_mass <= 0.0:
        return force
    k_t = 1.0 / float(np.median(stem.tangential_compliance(tilt)))
    fs = 1.0 / dt
    # Pre-warp so the discrete filter keeps the continuous natural frequency.
    omega = 2.0 * fs * np.tan(min(np.sqrt(k_t / stem.tip_mass), 0.9 * np.pi * fs) / (2.0 * fs))
    b, a = bilinear([omega * omega], [1.0, 2.0 * stem.damping_ratio * omega, omega * omega], fs)
    out = np.array(force, dtype=np.float64)
    zi = lfilter_zi(b, a)[:, None] * out[0, :2][None, :]
    out[:, :2], _ = lfilter(b, a, out[:, :2], axis=0, zi=zi)
    return out
