"""UR5e forward kinematics, geometric Jacobian and numerical inverse kinematics (vectorised).

Every function takes joint angles of shape (N, 6) and works on all N samples at once. The
inverse kinematics follows the tool path: a coarse pass solves every ``stride``-th sample
sequentially, each seeded from the previous one (so the solution stays on one branch),
then cubic interpolation seeds a few vectorised Newton steps on every sample.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, Slerp

from physics.robot.ur5e import F64, UR5E, UR5eModel, cross

log = logging.getLogger(__name__)


class IKError(RuntimeError):
    """The inverse kinematics did not reach the requested poses."""


def link_transforms(q: F64, model: UR5eModel = UR5E) -> F64:
    """Return the frames T_0..T_6 of every sample in the base frame, shape (N, 7, 4, 4)."""
    q = np.atleast_2d(q)
    n = q.shape[0]
    ct, st = np.cos(q), np.sin(q)
    ca, sa = np.cos(model.alpha), np.sin(model.alpha)
    frames = np.zeros((n, 7, 4, 4))
    frames[:, :, 3, 3] = 1.0
    frames[:, 0, :3, :3] = np.eye(3)
    # Standard DH, A_i = Rz(θ) Tz(d) Tx(a) Rx(α), composed column by column: with the
    # previous axes x, y, z the new ones are x' = cθ x + sθ y, y' = cα(−sθ x + cθ y) + sα z,
    # z' = −sα(−sθ x + cθ y) + cα z, and the origin moves by a x' + d z. (Elementwise on
    # (N, 3) columns: much faster than N batched 4 × 4 products.)
    x, y, z = (np.tile(e, (n, 1)) for e in np.eye(3))
    o = np.zeros((n, 3))
    for i in range(6):
        c, s_ = ct[:, i, None], st[:, i, None]
        x_new = c * x + s_ * y
        w = c * y - s_ * x
        o = o + model.a[i] * x_new + model.d[i] * z
        y, z = ca[i] * w + sa[i] * z, ca[i] * z - sa[i] * w
        x = x_new
        frames[:, i + 1, :3, 0] = x
        frames[:, i + 1, :3, 1] = y
        frames[:, i + 1, :3, 2] = z
        frames[:, i + 1, :3, 3] = o
    return frames


def forward(q: F64, model: UR5eModel = UR5E) -> F64:
    """Return the flange pose of every sample in the base frame, shape (N, 4, 4)."""
    return link_transforms(q, model)[:, 6]


def jacobian_from_frames(frames: F64, point: F64) -> F64:
    """Return the geometric Jacobian (N, 6, 6) of a point (N, 3) rigidly attached to link 6.

    Rows 0-2 map joint rates to the point's linear velocity, rows 3-5 to the angular
    velocity, both in the base frame.
    """
    z = frames[:, :6, :3, 2]  # (N, 6, 3) joint axes z_0..z_5
    o = frames[:, :6, :3, 3]  # (N, 6, 3) joint origins
    jac = np.empty((frames.shape[0], 6, 6))
    jac[:, :3, :] = cross(z, point[:, None, :] - o).transpose(0, 2, 1)
    jac[:, 3:, :] = z.transpose(0, 2, 1)
    return jac


def jacobian(q: F64, offset: F64 | None = None, model: UR5eModel = UR5E) -> F64:
    """Return the geometric Jacobian (N, 6, 6) at the flange or at a flange-frame offset."""
    frames = link_transforms(q, model)
    flange = frames[:, 6]
    point = flange[:, :3, 3] if offset is None else flange[:, :3, 3] + flange[:, :3, :3] @ offset
    return jacobian_from_frames(frames, point)


def pose_error(current: F64, target: F64) -> F64:
    """Return the 6-D error (position, small-angle rotation) from current to target poses."""
    err = np.empty((current.shape[0], 6))
    err[:, :3] = target[:, :3, 3] - current[:, :3, 3]
    # 0.5 Σ_k c_k × t_k is the rotation vector for small errors and stays well defined.
    err[:, 3:] = 0.5 * cross(current[:, :3, :3].transpose(0, 2, 1),
                                target[:, :3, :3].transpose(0, 2, 1)).sum(axis=1)
    return err


def _newton(q: F64, target: F64, model: UR5eModel, iters: int, damping: float,
            tol: float = 0.0) -> F64:
    """Run Newton steps on every sample at once (stop early below tol).

    With ``damping`` > 0 the step is damped least squares (robust far from the solution);
    with 0 it is a plain square solve (fast, for the final full-rate polish).
    """
    eye = np.eye(6)
    for _ in range(iters):
        frames = link_transforms(q, model)
        err = pose_error(frames[:, 6], target)
        if tol and float(np.abs(err).max()) < tol:
            break
        jac = jacobian_from_frames(frames, frames[:, 6, :3, 3])
        if damping > 0.0:
            jt = jac.transpose(0, 2, 1)
            step = jt @ np.linalg.solve(jac @ jt + damping * eye, err[..., None])
        else:
            step = np.linalg.solve(jac, err[..., None])
        q = q + step[..., 0]
    return q


def residual(q: F64, target: F64, model: UR5eModel = UR5E) -> F64:
    """Return the position error norm (m) per sample of joint angles q against target poses."""
    return np.asarray(np.linalg.norm(pose_error(forward(q, model), target)[:, :3], axis=1))


def _continuation(seed: F64, target: F64, model: UR5eModel, steps: int = 4) -> F64:
    """Walk from the seed's pose to one target pose in small steps (stays on the branch)."""
    start = forward(seed[None, :], model)[0]
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([start[:3, :3], target[:3, :3]])))
    q = seed[None, :]
    for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
        pose = np.eye(4)
        pose[:3, :3] = slerp([s]).as_matrix()[0]
        pose[:3, 3] = (1.0 - s) * start[:3, 3] + s * target[:3, 3]
        q = _newton(q, pose[None], model, iters=8, damping=1e-6, tol=1e-4)
    return _newton(q, target[None], model, iters=10, damping=1e-10, tol=1e-9)


def _coarse_sequential(q0: F64, target: F64, model: UR5eModel) -> F64:
    """Solve poses one by one, each seeded by extrapolating the previous two (fallback)."""
    coarse = np.empty((target.shape[0], 6))
    q_prev, step = q0[None, :], np.zeros((1, 6))
    for k in range(target.shape[0]):
        q_new = _newton(q_prev + step, target[k:k + 1], model, iters=8, damping=1e-8, tol=1e-7)
        step, q_prev = q_new - q_prev, q_new
        coarse[k] = q_prev[0]
    return coarse


def inverse_path(target: F64, seed: F64, *, model: UR5eModel = UR5E, stride: int = 15,
                 tol: float = 1e-6, max_jump: float = 0.2) -> F64:
    """Return joint angles (N, 6) that put the flange on the target poses (N, 4, 4)."""
    return inverse_path_frames(target, seed, model=model, stride=stride, tol=tol,
                               max_jump=max_jump)[0]


def inverse_path_frames(target: F64, seed: F64, *, model: UR5eModel = UR5E, stride: int = 15,
                        tol: float = 1e-6, max_jump: float = 0.2) -> tuple[F64, F64]:
    """Return joint angles (N, 6) on the target poses and their link frames (N, 7, 4, 4).

    ``seed`` (6,) is a configuration near the first pose (it picks the IK branch). The
    coarse samples are first solved together from the first solution (a swabbing
    template is small next to the arm, so Newton stays on that branch); if any step
    between neighbours jumps by more than ``max_jump`` rad, they are re-solved one by one.
    """
    n = target.shape[0]
    coarse_idx = np.unique(np.r_[np.arange(0, n, stride), n - 1])
    q0 = _continuation(np.asarray(seed, dtype=np.float64), target[0], model)[0]
    coarse = _newton(np.repeat(q0[None, :], coarse_idx.size, axis=0), target[coarse_idx], model,
                     iters=12, damping=1e-8, tol=1e-9)
    jumps = np.abs(np.diff(np.vstack([q0, coarse]), axis=0)).max()
    if jumps > max_jump or residual(coarse, target[coarse_idx], model).max() > tol:
        log.debug("IK: batch coarse pass jumped %.3f rad; solving sequentially", jumps)
        coarse = _coarse_sequential(q0, target[coarse_idx], model)
    if coarse_idx.size > 1:
        q = CubicSpline(coarse_idx, coarse, axis=0)(np.arange(n))
    else:
        q = np.repeat(coarse, n, axis=0)
    q = _newton(q, target, model, iters=1, damping=0.0)  # the 20 Hz spline is ~1e-5 m off
    frames = link_transforms(q, model)
    err = np.linalg.norm(pose_error(frames[:, 6], target)[:, :3], axis=1)
    worst = float(err.max())
    if worst > tol * 100:
        raise IKError(
            f"inverse kinematics left a {worst * 1e3:.3f} mm position error at sample "
            f"{int(err.argmax())}: the path leaves the UR5e's workspace or passes a "
            "singularity; move the template (robot.template_x/_y) or reduce the tilt"
        )
    return q, frames
