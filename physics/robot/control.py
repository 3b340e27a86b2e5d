"""Joint friction and the UR5e joint controller that produces the commanded torques.

The logged torque is the controller's command (RTDE ``target_moment``)::

    τ_cmd = RNEA(q_ref, q̇_ref, q̈_ref; arm + tool payload) + friction_model(q̇_ref) + PD(e)

The tracking error e = q - q_ref is what the disturbance d the model does not know about
(the contact torque Jᵀ·w, the friction the model gets wrong, small torque ripple) drives
through the closed loop, per joint: m_j ë + k_d ė + k_p e = d. In steady state the PD term
cancels d, so contact reaches the torques as -Jᵀ·w, low-passed by the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from physics.params import RegimeParams
from physics.robot.ur5e import F64

JOINTS = range(1, 7)
RIPPLE_SCALE = np.array([1.0, 1.0, 1.0, 28 / 150, 28 / 150, 28 / 150])


@dataclass(frozen=True)
class Friction:
    """Viscous plus tanh-smoothed Coulomb joint friction, per joint."""

    coulomb: F64  # (6,) N·m
    viscous: F64  # (6,) N·m·s/rad
    smoothing: float  # rad/s: velocity over which Coulomb friction builds up

    def torque(self, dq: F64) -> F64:
        """Return the friction torque opposing motion, shape like dq (N, 6)."""
        return np.asarray(self.coulomb * np.tanh(dq / self.smoothing) + self.viscous * dq)

    def scaled(self, factor: float) -> Friction:
        """Return this friction with every coefficient multiplied by factor."""
        return Friction(self.coulomb * factor, self.viscous * factor, self.smoothing)


@dataclass(frozen=True)
class ControllerConfig:
    """Closed-loop joint controller and friction parameters (from ``[common.controller]``)."""

    friction: Friction
    bandwidth_hz: float  # closed-loop natural frequency of the position loop
    damping_ratio: float
    friction_model_error: float  # actual friction / modelled friction
    ripple_nm: float  # rms torque ripple the model does not know about, N·m (joints 1-3)
    armature: F64  # (6,) reflected motor-rotor inertia, kg·m²
    joint_friction: bool
    tracking_error: bool

    @classmethod
    def from_params(cls, p: RegimeParams) -> ControllerConfig:
        """Read the controller section of a regime's parameters."""
        friction = Friction(
            coulomb=np.array([p[f"controller.coulomb{j}"] for j in JOINTS]),
            viscous=np.array([p[f"controller.viscous{j}"] for j in JOINTS]),
            smoothing=p["controller.coulomb_smoothing"],
        )
        return cls(
            friction=friction,
            bandwidth_hz=p["controller.bandwidth_hz"],
            damping_ratio=p["controller.damping_ratio"],
            friction_model_error=p["controller.friction_model_error"],
            ripple_nm=p["controller.ripple_nm"],
            armature=np.array([p["controller.armature_base"]] * 3
                              + [p["controller.armature_wrist"]] * 3),
            joint_friction=p.enabled("joint_friction"),
            tracking_error=p.enabled("tracking_error"),
        )


@dataclass
class JointTrajectory:
    """Measured joint positions, velocities and the commanded torques, each (N, 6)."""

    q: F64
    dq: F64
    tau: F64
    tracking_error: F64


def _loop_response(disturbance: F64, inertia: F64, cfg: ControllerConfig,
                   dt: float) -> tuple[F64, F64]:
    """Return e and ė of m ë + k_d ė + k_p e = d for every joint (bilinear discretisation)."""
    w = 2.0 * np.pi * cfg.bandwidth_hz
    # One unit-inertia filter serves every joint: the inertia only scales the input.
    b, a = signal.bilinear([1.0], [1.0, 2.0 * cfg.damping_ratio * w, w * w], fs=1.0 / dt)
    e = signal.lfilter(b, a, disturbance / inertia, axis=0)
    de = np.gradient(e, dt, axis=0)
    return e, de


def track(*, q_ref: F64, dq_ref: F64, feedforward: F64, contact_torque: F64,
          inertia: F64, cfg: ControllerConfig, dt: float,
          rng: np.random.Generator) -> JointTrajectory:
    """Close the loop around the reference: return measured q, q̇ and commanded τ.

    ``feedforward`` is the rigid-body model torque along the reference, ``contact_torque``
    is Jᵀ·w of the environment's wrench, ``inertia`` (6,) the effective joint inertias.
    """
    n = q_ref.shape[0]
    if cfg.joint_friction:
        friction_model = cfg.friction.torque(dq_ref)
        friction_actual = cfg.friction.scaled(cfg.friction_model_error).torque(dq_ref)
    else:
        friction_model = friction_actual = np.zeros_like(dq_ref)
    # Ripple: white torque noise, low-passed at ~20 Hz (gear and cable effects, est).
    b, a = signal.butter(2, 20.0 * 2 * dt)
    ripple = signal.lfilter(b, a, rng.normal(0.0, 1.0, size=(n, 6)), axis=0)
    # Wrist joints have ~5x smaller drives (28 vs 150 N·m), so proportionally less ripple.
    ripple *= cfg.ripple_nm * RIPPLE_SCALE / max(float(ripple.std()), 1e-12)
    disturbance = contact_torque - (friction_actual - friction_model) + ripple
    if cfg.tracking_error:
        inertia = inertia + cfg.armature  # the loop moves the rotors too
        e, de = _loop_response(disturbance, inertia, cfg, dt)
        w = 2.0 * np.pi * cfg.bandwidth_hz
        kp, kd = inertia * w * w, inertia * 2.0 * cfg.damping_ratio * w
        pd = -kp * e - kd * de
    else:
        e = de = np.zeros_like(q_ref)
        pd = -disturbance  # perfect rejection: the loop cancels d instantly
    tau = feedforward + friction_model + pd
    return JointTrajectory(q=q_ref + e, dq=dq_ref + de, tau=tau, tracking_error=e)
