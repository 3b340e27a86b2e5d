"""Drive the UR5e along a flange path: IK, rigid-body feed-forward, contact torque, control."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics.params import RegimeParams
from physics.robot.control import ControllerConfig, JointTrajectory, track
from physics.robot.dynamics import Payload, rnea, with_payload
from physics.robot.kinematics import inverse_path_frames, jacobian_from_frames, link_transforms
from physics.robot.ur5e import F64, UR5E, UR5eModel

#: A wiping configuration (tool down, elbow up, ~0.45 m in front): picks the IK branch.
WIPE_SEED = np.array([-0.16, -1.59, 2.09, -2.01, -1.23, -1.74])


@dataclass
class ArmResult:
    """Joint channels of a trial plus the torque parts the report looks at."""

    joints: JointTrajectory
    contact: F64  # (N, 6) Jᵀ·w of the environment's wrench, N·m
    feedforward: F64  # (N, 6) rigid-body model torque along the reference, N·m


def surface_offset(p: RegimeParams) -> F64:
    """Return the origin of the surface frame S in the robot base frame."""
    return np.array([0.0, 0.0, p["robot.surface_z"]])


def tool_model(p: RegimeParams) -> UR5eModel:
    """Return the UR5e model with the tool's mass merged in as the payload."""
    return with_payload(UR5E, Payload(mass=p["tool.mass"], com=(0.0, 0.0, p["tool.com_z"])))


def flange_targets(position: F64, rotation: F64, p: RegimeParams) -> F64:
    """Return flange poses (N, 4, 4) in the base frame from positions/rotations in S."""
    n = position.shape[0]
    target = np.zeros((n, 4, 4))
    target[:, :3, :3] = rotation
    target[:, :3, 3] = position + surface_offset(p)
    target[:, 3, 3] = 1.0
    return target


def joint_inertia(q: F64, model: UR5eModel) -> F64:
    """Return the diagonal of the joint-space inertia matrix M(q) at one configuration (6,)."""
    qs = np.repeat(q[None, :], 6, axis=0)
    cols = rnea(qs, np.zeros((6, 6)), np.eye(6), model, gravity=0.0)
    return np.asarray(np.diag(cols))


@dataclass
class ArmSetup:
    """What driving the arm along q_ref needs that does not depend on the contact wrench."""

    q_ref: F64
    dq_ref: F64
    feedforward: F64  # (N, 6) rigid-body model torque along the reference
    jacobian: F64  # (N, 6, 6) flange Jacobian along the reference
    inertia: F64  # (6,) effective joint inertias at the start
    cfg: ControllerConfig
    dt: float


def prepare_arm(*, q_ref: F64, p: RegimeParams, dt: float, tracking: bool | None = None,
                frames: F64 | None = None) -> ArmSetup:
    """Compute the wrench-independent part of ``drive_arm`` once.

    The simulator's closed loop (``physics.simulate.close_the_loop``) drives the arm
    along the same reference several times with a changing wrench; the inverse dynamics
    along the reference are most of the cost and are the same every time.
    """
    model = tool_model(p)
    dq_ref = np.gradient(q_ref, dt, axis=0)
    ddq_ref = np.gradient(dq_ref, dt, axis=0)
    if frames is None:
        frames = link_transforms(q_ref, model)
    feedforward = rnea(q_ref, dq_ref, ddq_ref, model, frames=frames)
    jac = jacobian_from_frames(frames, frames[:, 6, :3, 3])
    cfg = ControllerConfig.from_params(p)
    if tracking is not None:
        cfg = ControllerConfig(**{**cfg.__dict__, "tracking_error": tracking})
    return ArmSetup(q_ref=q_ref, dq_ref=dq_ref, feedforward=feedforward, jacobian=jac,
                    inertia=joint_inertia(q_ref[0], model), cfg=cfg, dt=dt)


def drive_prepared(setup: ArmSetup, wrench: F64, rng: np.random.Generator) -> ArmResult:
    """Return measured joints and commanded torques for one wrench on a prepared arm."""
    contact = np.einsum("nji,nj->ni", setup.jacobian, wrench)  # Jᵀ·w
    joints = track(q_ref=setup.q_ref, dq_ref=setup.dq_ref, feedforward=setup.feedforward,
                   contact_torque=contact, inertia=setup.inertia, cfg=setup.cfg, dt=setup.dt,
                   rng=rng)
    return ArmResult(joints=joints, contact=contact, feedforward=setup.feedforward)


def drive_arm(*, q_ref: F64, wrench: F64, p: RegimeParams, rng: np.random.Generator,
              dt: float, tracking: bool | None = None,
              frames: F64 | None = None) -> ArmResult:
    """Return measured joints and commanded torques along a joint reference q_ref (N, 6).

    ``wrench`` (N, 6) is what the environment applies to the robot at the flange, in S
    (force, moment about the flange origin); S has the base frame's axes, so it maps to
    joint torques with the flange Jacobian's transpose. ``tracking`` overrides the
    ``tracking_error`` effect (replay passes False: its q is already the measured one);
    ``frames`` are q_ref's link frames when the caller has them (the IK does).
    """
    setup = prepare_arm(q_ref=q_ref, p=p, dt=dt, tracking=tracking, frames=frames)
    return drive_prepared(setup, wrench, rng)


def solve_path(position: F64, rotation: F64, p: RegimeParams) -> tuple[F64, F64]:
    """Return the joint reference (N, 6) along the planned flange path and its link frames."""
    return inverse_path_frames(flange_targets(position, rotation, p), WIPE_SEED)
