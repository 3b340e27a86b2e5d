"""The wet cellulose sponge: nonlinear stiffness, two-time relaxation, hysteresis, stiffening.

Template after Deng, Davies & Bajaj (J. Sound Vib. 2003): F = k1·x + k2·x² + k3·x³ plus
relaxing internal variables. Here the relaxation acts on the whole elastic backbone
(quasi-linear viscoelasticity, see :mod:`physics.contact.element`): a fast (0.05–0.3 s)
and a slow (1–10 s) Prony term relax 20–40 % of the force under a hold. A rate-independent
part (three stop operators, widths 0.5×, 1×, 3× ``play_width``) widens the loop: fibres
rubbing on one another. During a trial the sponge stiffens by up to ``stiffening`` as its
water buffer is squeezed out: the squeezed fraction b follows db = (1 − b)·F·dt / dose.

Effect switches: ``sponge_nonlinear`` (off: k2 = k3 = 0), ``sponge_relaxation`` (off:
purely elastic, F = E), ``sponge_hysteresis`` (off: h = 0), ``sponge_stiffening``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics.contact.element import element_vector
from physics.params import RegimeParams

PLAY_SCALES = (0.5, 1.0, 3.0)  # widths of the stop operators, × play_width
PLAY_WEIGHTS = (0.4, 0.35, 0.25)


@dataclass(frozen=True)
class SpongeParams:
    """Parameters of the wet sponge for one trial, with its effect switches applied."""

    k1: float  # N/m, small-strain instantaneous stiffness
    k2: float  # N/m²
    k3: float  # N/m³
    thickness: float  # m, uncompressed
    relax_fast: float
    tau_fast: float  # s
    relax_slow: float
    tau_slow: float  # s
    hysteresis: float
    play_width: float  # m
    stiffening: float  # fraction the stiffness grows when the buffer is fully squeezed out
    squeeze_dose: float  # N·s of load that squeezes out 63 % of the buffer
    shear_ratio: float  # tangential / normal stiffness

    @classmethod
    def from_params(cls, p: RegimeParams) -> SpongeParams:
        """Read the ``sponge.*`` parameters and apply the sponge effect switches."""
        nonlinear = p.enabled("sponge_nonlinear")
        relax = p.enabled("sponge_relaxation")
        return cls(
            k1=p["sponge.k1"],
            k2=p["sponge.k2"] if nonlinear else 0.0,
            k3=p["sponge.k3"] if nonlinear else 0.0,
            thickness=p["sponge.thickness"],
            relax_fast=p["sponge.relax_fast"] if relax else 0.0,
            tau_fast=p["sponge.tau_fast"],
            relax_slow=p["sponge.relax_slow"] if relax else 0.0,
            tau_slow=p["sponge.tau_slow"],
            hysteresis=p["sponge.hysteresis"] if p.enabled("sponge_hysteresis") else 0.0,
            play_width=p["sponge.play_width"],
            stiffening=p["sponge.stiffening"] if p.enabled("sponge_stiffening") else 0.0,
            squeeze_dose=p["sponge.squeeze_dose"],
            shear_ratio=p["sponge.shear_ratio"],
        )

    def element(self) -> np.ndarray:
        """Return the compiled-chain parameter vector of the sponge."""
        return element_vector(
            a1=self.k1, a2=self.k2, a3=self.k3, hysteresis=self.hysteresis,
            play_widths=tuple(s * self.play_width for s in PLAY_SCALES),
            play_weights=PLAY_WEIGHTS,
            relax=(self.relax_fast, self.relax_slow), tau=(self.tau_fast, self.tau_slow),
        )

    def elastic_force(self, x: float, *, loading: bool = True, relaxed: bool = False) -> float:
        """Return the quasi-static force at compression x (loading branch, fresh sponge)."""
        x = max(x, 0.0)
        poly = x * (self.k1 + x * (self.k2 + x * self.k3))
        branch = 1.0 + (self.hysteresis if loading else -self.hysteresis)
        remain = 1.0 - self.relax_fast - self.relax_slow if relaxed else 1.0
        return poly * branch * remain
