"""The swabbed surface: its compliance, texture and impact response.

* Wood and stainless steel are rigid (k_env ≫ k_sponge): they add no compliance. The
  viscoelastic composite (foam-backed) is one more element in series, 0.3–3 N/mm, with
  its own Prony relaxation (τ 1–10 s) and play hysteresis, together 30–60 % loop loss
  (``surface_compliance`` off: rigid; ``surface_viscoelastic`` off: elastic).
* Texture is a height field z_s(x, y), a sum of random cosines with wavelengths
  ``texture_lambda_min``…``max``; wood's run across the grain (``texture_spread`` small),
  the others' in every direction. It enters the chain as extra penetration, so the force
  it makes scales with the chain's stiffness and its frequency with the sliding speed
  (wood: 3–15 mm at 30–150 mm/s is 5–30 Hz, sized for 0.05–0.2 N rms with the standard
  tool) (``surface_texture``).
* Impact: at touch-down the sponge's leading mass meets the surface at the approach speed
  v; a short pulse of peak Z·v (Z the local impedance, large on steel) is added to the
  normal force (``impact_transients``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from physics.contact._jit import njit
from physics.contact.element import element_vector
from physics.params import RegimeParams

F64 = NDArray[np.float64]
TEXTURE_WAVES = 48  # cosines in the texture field
PLAY_SCALES = (0.5, 1.0, 3.0)
PLAY_WEIGHTS = (0.4, 0.35, 0.25)


@dataclass(frozen=True)
class SurfaceParams:
    """Parameters of the surface for one trial, with its effect switches applied."""

    stiffness: float  # N/m, 0 = rigid
    relax: float
    tau: float  # s
    hysteresis: float
    play_width: float  # m
    texture_rms: float  # m, height
    texture_lambda_min: float  # m
    texture_lambda_max: float  # m
    texture_spread: float  # rad, spread of the texture's wave directions (π: isotropic)
    impact_impedance: float  # N·s/m
    impact_tau: float  # s, time to the pulse peak
    eta_shift: float  # change of the FSR load-distribution factor on this surface

    @classmethod
    def from_params(cls, p: RegimeParams) -> SurfaceParams:
        """Read the ``surface.*`` parameters and apply the surface effect switches."""
        compliant = p.enabled("surface_compliance") and p["surface.stiffness"] > 0.0
        visco = compliant and p.enabled("surface_viscoelastic")
        return cls(
            stiffness=p["surface.stiffness"] if compliant else 0.0,
            relax=p["surface.relax"] if visco else 0.0,
            tau=p["surface.tau"],
            hysteresis=p["surface.hysteresis"] if visco else 0.0,
            play_width=p["surface.play_width"],
            texture_rms=p["surface.texture_rms"] if p.enabled("surface_texture") else 0.0,
            texture_lambda_min=p["surface.texture_lambda_min"],
            texture_lambda_max=p["surface.texture_lambda_max"],
            texture_spread=p["surface.texture_spread"],
            impact_impedance=(p["surface.impact_impedance"]
                              if p.enabled("impact_transients") else 0.0),
            impact_tau=p["surface.impact_tau"],
            eta_shift=p["surface.eta_shift"] if compliant else 0.0,
        )

    @property
    def rigid(self) -> bool:
        """Return whether the surface adds no compliance to the chain."""
        return self.stiffness <= 0.0

    def element(self) -> np.ndarray:
        """Return the compiled-chain parameter vector of the surface (unused when rigid)."""
        return element_vector(
            a1=max(self.stiffness, 1.0), hysteresis=self.hysteresis,
            play_widths=tuple(s * self.play_width for s in PLAY_SCALES),
            play_weights=PLAY_WEIGHTS, relax=(self.relax, 0.0), tau=(self.tau, 1.0),
        )

    def compliance(self, *, loading: bool = True, relaxed: bool = False) -> float:
        """Return the quasi-static compliance of the surface, m/N (0 when rigid)."""
        if self.rigid:
            return 0.0
        branch = 1.0 + (self.hysteresis if loading else -self.hysteresis)
        remain = 1.0 - self.relax if relaxed else 1.0
        return 1.0 / (self.stiffness * branch * remain)


def texture_height(xy: F64, surface: SurfaceParams, rng: np.random.Generator) -> F64:
    """Return the surface height (N,) under the tip path xy (N, 2) of one trial, m."""
    n = xy.shape[0]
    # Draw the field even when it is switched off so the generator's stream stays aligned.
    k = 2.0 * np.pi / np.exp(rng.uniform(np.log(surface.texture_lambda_min),
                                         np.log(surface.texture_lambda_max), TEXTURE_WAVES))
    grain = rng.uniform(0.0, np.pi)  # the across-grain direction of this piece
    angle = grain + rng.uniform(-1.0, 1.0, TEXTURE_WAVES) * surface.texture_spread
    phase = rng.uniform(0.0, 2.0 * np.pi, TEXTURE_WAVES)
    if surface.texture_rms <= 0.0:
        return np.zeros(n)
    amp = surface.texture_rms * np.sqrt(2.0 / TEXTURE_WAVES)
    return _wave_sum(np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]),
                     k * np.cos(angle), k * np.sin(angle), phase, amp)


@njit
def _wave_sum(x: np.ndarray, y: np.ndarray, kx: np.ndarray, ky: np.ndarray,
              phase: np.ndarray, amp: float) -> np.ndarray:
    """Return amp · Σ cos(kx·x + ky·y + phase) per sample."""
    out = np.zeros(x.shape[0])
    for i in range(x.shape[0]):
        acc = 0.0
        for j in range(kx.shape[0]):
            acc += math.cos(kx[j] * x[i] + ky[j] * y[i] + phase[j])
        out[i] = amp * acc
    return out
