"""UR5e robot model: kinematics, Jacobian, inverse kinematics, inverse dynamics, control."""

from physics.robot.control import ControllerConfig, Friction, JointTrajectory, track
from physics.robot.dynamics import Payload, gravity_torque, rnea, with_payload
from physics.robot.kinematics import (
    IKError,
    forward,
    inverse_path,
    jacobian,
    jacobian_from_frames,
    link_transforms,
)
from physics.robot.ur5e import GRAVITY, UR5E, UR5eModel

__all__ = [
    "GRAVITY",
    "UR5E",
    "ControllerConfig",
    "Friction",
    "IKError",
    "JointTrajectory",
    "Payload",
    "UR5eModel",
    "forward",
    "gravity_torque",
    "inverse_path",
    "jacobian",
    "jacobian_from_frames",
    "link_transforms",
    "rnea",
    "track",
    "with_payload",
]
