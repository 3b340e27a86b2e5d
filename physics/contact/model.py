"""``simulate_contact``: the contact chain over one trial, in the surface frame S."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics.contact import chain
from physics.contact.distribution import DistributionParams, load_distribution
from physics.contact.friction import FrictionParams
from physics.contact.sponge import SpongeParams
from physics.contact.stem import StemParams, bend_rotation, deflection, tool_axis
from physics.contact.surface import SurfaceParams, texture_height
from physics.interfaces import ContactResult, TipKinematics
from physics.params import RegimeParams


@dataclass(frozen=True)
class ChainParams:
    """Every parameter the contact chain reads, resolved once per trial."""

    sponge: SpongeParams
    stem: StemParams
    surface: SurfaceParams
    friction: FrictionParams
    distribution: DistributionParams
    impact_rearm: float  # s out of contact before a touch-down counts as a new impact

    @classmethod
    def from_params(cls, p: RegimeParams) -> ChainParams:
        """Resolve the chain's parameters and effect switches from a regime."""
        return cls(
            sponge=SpongeParams.from_params(p),
            stem=StemParams.from_params(p),
            surface=SurfaceParams.from_params(p),
            friction=FrictionParams.from_params(p),
            distribution=DistributionParams.from_params(p),
            impact_rearm=p["contact.impact_rearm"],
        )

    def scalars(self) -> np.ndarray:
        """Pack the chain's scalar parameters for the compiled loop."""
        sp = np.zeros(chain.SP_SIZE)
        sp[chain.STIFFENING] = self.sponge.stiffening
        sp[chain.DOSE] = self.sponge.squeeze_dose
        sp[chain.SHEAR] = self.sponge.shear_ratio
        sp[chain.STEM_ON] = float(self.stem.bending)
        sp[chain.SURF_ON] = float(not self.surface.rigid)
        sp[chain.IMPEDANCE] = self.surface.impact_impedance
        sp[chain.IMPACT_TAU] = self.surface.impact_tau
        sp[chain.REARM] = self.impact_rearm
        return sp


def _check(kin: TipKinematics) -> None:
    n = kin.t.shape[0]
    if n < 2:
        raise ValueError("simulate_contact needs at least two samples of tip kinematics")
    for name in ("position", "velocity"):
        if getattr(kin, name).shape != (n, 3):
            raise ValueError(f"TipKinematics.{name} must be (N, 3) with N = {n}, "
                             f"got {getattr(kin, name).shape}")
    if np.any(np.diff(kin.t) <= 0):
        raise ValueError("TipKinematics.t must be strictly increasing")


def simulate_contact(kin: TipKinematics, params: RegimeParams,
                     rng: np.random.Generator) -> ContactResult:
    """Run the stem + sponge + surface chain with friction over one trial's tip kinematics.

    ``params`` are the trial's drawn parameters; ``rng`` draws the surface texture. The
    result's ``force`` is the force of the surface on the tool tip in S (z: normal).
    ``extras`` adds ``sponge_buffer`` (squeezed-out fraction), ``impact_force`` (N),
    ``stick`` (1 while the contact point sticks) and ``texture_height`` (m).
    """
    _check(kin)
    cp = ChainParams.from_params(params)
    t = np.ascontiguousarray(kin.t, dtype=np.float64)
    pos = np.asarray(kin.position, dtype=np.float64)
    vel = np.asarray(kin.velocity, dtype=np.float64)
    tilt = np.ascontiguousarray(kin.tilt, dtype=np.float64)
    heading = np.asarray(kin.tilt_axis_angle, dtype=np.float64)
    texture = texture_height(pos[:, :2], cp.surface, rng)
    pen = np.ascontiguousarray(-pos[:, 2] + texture)
    speed = np.ascontiguousarray(np.hypot(vel[:, 0], vel[:, 1]))
    out = chain.run(t, pen, tilt, np.ascontiguousarray(pos[:, 0]),
                    np.ascontiguousarray(pos[:, 1]), speed, np.ascontiguousarray(vel[:, 2]),
                    np.ascontiguousarray(cp.stem.tangential_compliance(tilt)),
                    cp.sponge.element(), cp.stem.element(), cp.surface.element(),
                    cp.scalars(), cp.friction.vector())
    normal = out[:, chain.O_FN]
    force = np.column_stack([out[:, chain.O_FX], out[:, chain.O_FY], normal])
    axis = tool_axis(tilt, heading)
    stem_defl = deflection(force, out[:, chain.O_STEM_N], axis, cp.stem)
    rotation = bend_rotation(out[:, chain.O_STEM_LAT], cp.stem, cp.distribution.bend_rotation_max)
    eta = load_distribution(effective_tilt=tilt + rotation, heading=heading,
                            friction=force[:, :2], normal=normal,
                            strain=out[:, chain.O_XS] / cp.sponge.thickness,
                            shift=cp.surface.eta_shift, dist=cp.distribution)
    return ContactResult(
        force=force,
        normal=normal.copy(),
        sponge_compression=out[:, chain.O_XS].copy(),
        stem_deflection=stem_defl,
        surface_deflection=out[:, chain.O_XSURF].copy(),
        load_distribution=eta,
        extras={
            "sponge_buffer": out[:, chain.O_BUFFER].copy(),
            "impact_force": out[:, chain.O_IMPACT].copy(),
            "stick": out[:, chain.O_STUCK].copy(),
            "texture_height": texture,
        },
    )
