"""The load-distribution factor η: the share of the normal load over the FSR's active area.

The FSR sits in the middle of the sponge. It was calibrated with the tool upright on a
flat rigid platen (η = 1 there, up to the compression term). In use the tool is tilted
and the bent stem tilts the sponge face further, which moves the load toward the edge
(η falls with the effective tilt); compressing the sponge flattens it and spreads the
load back over the sensor (η rises with strain); a compliant counterface changes how the
sponge conforms (``surface.eta_shift``). Physics facts give η 0.7–1.1; the result is
clipped to [``contact.eta_min``, ``contact.eta_max``]. ``load_distribution`` off: η = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from physics.params import RegimeParams

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class DistributionParams:
    """Parameters of the load-distribution factor, with its effect switch applied."""

    enabled: bool
    tilt_slope: float  # 1/rad
    strain_slope: float  # per unit strain
    strain_ref: float
    lo: float
    hi: float
    bend_rotation_max: float  # rad

    @classmethod
    def from_params(cls, p: RegimeParams) -> DistributionParams:
        """Read the ``contact.*`` load-distribution parameters."""
        return cls(
            enabled=p.enabled("load_distribution"),
            tilt_slope=p["contact.eta_tilt"],
            strain_slope=p["contact.eta_strain"],
            strain_ref=p["contact.strain_ref"],
            lo=p["contact.eta_min"],
            hi=p["contact.eta_max"],
            bend_rotation_max=p["contact.bend_rotation_max"],
        )


def load_distribution(*, effective_tilt: F64, strain: F64, shift: float,
                      dist: DistributionParams) -> F64:
    """Return η (N,) from the sponge face's effective tilt (rad) and compressive strain."""
    if not dist.enabled:
        return np.ones_like(strain)
    eta = (1.0 - dist.tilt_slope * effective_tilt
           + dist.strain_slope * (strain - dist.strain_ref) + shift)
    return np.asarray(np.clip(eta, dist.lo, dist.hi))
