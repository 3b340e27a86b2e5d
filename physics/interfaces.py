"""Data passed between the simulator's stages (robot/motion → contact chain → sensors).

Frames: the *surface frame* S has its origin on the surface plane, z along the outward
normal (up), x/y in the plane. The *flange/sensor frame* F is the UR5e tool flange (the
wrist F/T sensor is mounted there, its axes aligned with the flange). The tool stem runs
along +z of F for ``stem_length`` to the sponge tip.

Sign conventions: ``penetration`` > 0 means the undeformed tool tip is *below* the
surface plane by that many metres (it is what the series chain stem + sponge + surface
must absorb); contact forces are the force the surface exerts *on the tool*, in S.
All arrays have one row per 300 Hz sample (N samples).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

#: Motion phase codes written to ``gt_phase`` (int8) — names shared with the diagnosis.
PHASES = ("free_air", "approach", "impact", "loading", "sliding", "reversal", "unloading",
          "lift_off")


@dataclass
class TipKinematics:
    """What the motion planner commands at the tool tip, in the surface frame S."""

    t: F64  # (N,) s
    position: F64  # (N, 3) undeformed tip position in S, m (z < 0 means below the surface)
    velocity: F64  # (N, 3) m/s
    tilt: F64  # (N,) rad, angle between the tool axis and the surface normal
    tilt_axis_angle: F64  # (N,) rad, in-plane heading of the direction the tool leans toward
    phase: NDArray[np.int8]  # (N,) index into PHASES

    @property
    def penetration(self) -> F64:
        """Commanded depth of the undeformed tip below the surface, m (≥ 0 in contact)."""
        return np.maximum(-self.position[:, 2], 0.0)


@dataclass
class ContactResult:
    """What the contact chain returns for one trial."""

    force: F64  # (N, 3) contact force on the tool tip in S, N (z = normal, x/y = friction)
    normal: F64  # (N,) normal force, N (≥ 0)
    sponge_compression: F64  # (N,) m
    stem_deflection: F64  # (N, 3) tip deflection of the stem in S, m
    surface_deflection: F64  # (N,) m (0 for rigid surfaces)
    load_distribution: F64  # (N,) η: share of the normal load over the FSR's active area
    extras: dict[str, F64] = field(default_factory=dict)  # further named gt_ series
