"""The load-distribution factor η: the share of the normal load over the FSR's active area.

The FSR sits in the middle of the sponge. It was calibrated with the tool upright on a
flat rigid platen (η = 1 there, up to the compression term). In use the load's centre of
pressure moves off the sensor, and η falls with how far it moves. Two in-plane shifts
add as vectors, both in units of an equivalent face tilt (rad):

* the tilted (and, by the bent stem, further tilted) sponge face presses with its edge
  on the lean side: θ_eff along the lean heading;
* friction tips the sponge like a block pushed over a floor: the pressure moves toward
  the leading edge by μ·thickness, i.e. ``eta_shear`` · (−F_t / F_N). Dragging the tool
  toward its lean adds to the tilt shift, pushing it against the lean takes it back, so
  the label depends on the stroke direction and the friction state.

η = 1 − ``eta_tilt`` · |shift| + ``eta_strain`` · (strain − ``strain_ref``) + surface shift:
compressing the sponge flattens it and spreads the load back over the sensor; a compliant
counterface changes how the sponge conforms (``surface.eta_shift``). Physics facts give η
0.7–1.1; the result is clipped to [``eta_min``, ``eta_max``]. ``load_distribution`` off:
η = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from physics.params import RegimeParams

F64 = NDArray[np.float64]
LOAD_FLOOR = 0.05  # N: below it the friction ratio is not defined (no contact)


@dataclass(frozen=True)
class DistributionParams:
    """Parameters of the load-distribution factor, with its effect switch applied."""

    enabled: bool
    tilt_slope: float  # 1/rad
    shear: float  # rad of equivalent tilt per unit friction ratio |F_t| / F_N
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
            shear=p["contact.eta_shear"],
            strain_slope=p["contact.eta_strain"],
            strain_ref=p["contact.strain_ref"],
            lo=p["contact.eta_min"],
            hi=p["contact.eta_max"],
            bend_rotation_max=p["contact.bend_rotation_max"],
        )


def load_distribution(*, effective_tilt: F64, heading: F64, friction: F64, normal: F64,
                      strain: F64, shift: float, dist: DistributionParams) -> F64:
    """Return η (N,) from the face's effective tilt and heading (rad), friction (N, 2) and
    normal force (N), and the sponge's compressive strain."""
    if not dist.enabled:
        return np.ones_like(strain)
    ratio = friction / np.maximum(normal, LOAD_FLOOR)[:, None]
    ratio[normal <= LOAD_FLOOR] = 0.0
    sx = effective_tilt * np.cos(heading) - dist.shear * ratio[:, 0]
    sy = effective_tilt * np.sin(heading) - dist.shear * ratio[:, 1]
    eta = (1.0 - dist.tilt_slope * np.hypot(sx, sy)
           + dist.strain_slope * (strain - dist.strain_ref) + shift)
    return np.asarray(np.clip(eta, dist.lo, dist.hi))
