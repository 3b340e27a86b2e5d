"""Rigid-body inverse dynamics of the UR5e (recursive Newton-Euler, vectorised over time).

``rnea(q, dq, ddq)`` returns M(q)q̈ + C(q,q̇)q̇ + g(q) for every sample at once: the loop
runs over the six links, every operation inside it over all N samples. The tool is a
payload rigidly fixed to the flange (its mass at ``com_z`` on the flange axis), merged
into link 6 with the parallel-axis theorem, the way the UR controller is told about it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from physics.robot.kinematics import link_transforms
from physics.robot.ur5e import F64, GRAVITY, UR5E, UR5eModel, cross, matvec, tmatvec


@dataclass(frozen=True)
class Payload:
    """A tool fixed to the flange: mass (kg) and COM offset in the flange frame (m)."""

    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)


def with_payload(model: UR5eModel, payload: Payload) -> UR5eModel:
    """Return the model with the payload merged into link 6 (mass, COM, inertia)."""
    if payload.mass <= 0.0:
        return model
    m6, c6 = model.mass[5], model.com[5]
    cp = np.asarray(payload.com, dtype=np.float64)
    m = m6 + payload.mass
    c = (m6 * c6 + payload.mass * cp) / m
    # Parallel axis: I_about_c = I_6 + m6 (|r|²E - r rᵀ) + mp (|s|²E - s sᵀ), kept diagonal
    # because both offsets lie (almost) on the flange axis.
    r, s = c6 - c, cp - c
    inertia6 = (model.inertia[5] + m6 * (r @ r - r * r) + payload.mass * (s @ s - s * s))
    mass = model.mass.copy()
    com = model.com.copy()
    inertia = model.inertia.copy()
    mass[5], com[5], inertia[5] = m, c, inertia6
    return replace(model, mass=mass, com=com, inertia=inertia)


def rnea(q: F64, dq: F64, ddq: F64, model: UR5eModel = UR5E,
         gravity: float = GRAVITY, frames: F64 | None = None) -> F64:
    """Return the joint torques (N, 6) that produce accelerations ddq at (q, dq)."""
    if frames is None:
        frames = link_transforms(q, model)
    n = q.shape[0]
    rot = frames[:, 1:, :3, :3]  # (N, 6, 3, 3) link frames 1..6
    org = frames[:, :, :3, 3]  # (N, 7, 3) origins o_0..o_6
    axis = frames[:, :6, :3, 2]  # (N, 6, 3) z_0..z_5: joint i turns about z_{i-1}
    # (N, 6, 3) centres of mass in the base frame
    com = matvec(rot, np.broadcast_to(model.com, rot.shape[:-1])) + org[:, 1:]
    omega = np.zeros((n, 3))
    alpha = np.zeros((n, 3))
    acc = np.zeros((n, 3))
    acc[:, 2] = gravity  # base accelerating upward = gravity acting on every link
    forces = np.empty((n, 6, 3))
    moments = np.empty((n, 6, 3))
    for i in range(6):
        z = axis[:, i]
        w_rel = dq[:, i, None] * z
        alpha = alpha + ddq[:, i, None] * z + cross(omega, w_rel)
        omega = omega + w_rel
        r = org[:, i + 1] - org[:, i]
        acc = acc + cross(alpha, r) + cross(omega, cross(omega, r))
        rc = com[:, i] - org[:, i + 1]
        acc_c = acc + cross(alpha, rc) + cross(omega, cross(omega, rc))
        # Inertia in the world frame: R diag(I) Rᵀ.
        # Inertia terms in the link frame, where the inertia is diagonal: R I Rᵀ v.
        r_i, inertia = rot[:, i], model.inertia[i]
        i_omega = matvec(r_i, inertia * tmatvec(r_i, omega))
        i_alpha = matvec(r_i, inertia * tmatvec(r_i, alpha))
        forces[:, i] = model.mass[i] * acc_c
        # Moment about the COM needed for the link's rotation.
        moments[:, i] = i_alpha + cross(omega, i_omega)
    tau = np.empty((n, 6))
    f_next = np.zeros((n, 3))
    n_next = np.zeros((n, 3))  # about o_i (the next joint's origin)
    for i in range(5, -1, -1):
        f = f_next + forces[:, i]
        # Moments about o_{i}: the joint i+1 axis passes through o_{i}.
        nm = (n_next + cross(org[:, i + 1] - org[:, i], f_next)
              + moments[:, i] + cross(com[:, i] - org[:, i], forces[:, i]))
        tau[:, i] = (nm * axis[:, i]).sum(axis=1)
        f_next, n_next = f, nm
    return tau


def gravity_torque(q: F64, model: UR5eModel = UR5E) -> F64:
    """Return the gravity torques g(q), shape (N, 6)."""
    zeros = np.zeros_like(np.atleast_2d(q))
    return rnea(np.atleast_2d(q), zeros, zeros, model)
