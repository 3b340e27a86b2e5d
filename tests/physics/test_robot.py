"""UR5e kinematics and dynamics against hand-derived poses and independent formulations."""

from __future__ import annotations

import numpy as np
import pytest

from physics.robot import (
    UR5E,
    Payload,
    forward,
    gravity_torque,
    inverse_path,
    jacobian,
    link_transforms,
    rnea,
    with_payload,
)
from physics.robot.arm import WIPE_SEED

RNG = np.random.default_rng(7)
POSES = RNG.uniform(-np.pi, np.pi, size=(4, 6))


def test_forward_matches_hand_derived_poses() -> None:
    zero = forward(np.zeros((1, 6)))[0]
    # Arm stretched along -x: x = a2 + a3, y = -(d4 + d6), z = d1 - d5.
    np.testing.assert_allclose(zero[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-9)
    home = forward(np.array([[0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]]))[0]
    # Upper arm up, forearm and wrist-2 offset along -x, wrist 3 (d6) pointing down.
    np.testing.assert_allclose(home[:3, 3], [-(0.3922 + 0.0997), -0.1333,
                                             0.1625 + 0.425 - 0.0996], atol=1e-9)
    np.testing.assert_allclose(home[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)


def test_model_uses_ur5e_not_ur5_values() -> None:
    assert UR5E.a[2] == pytest.approx(-0.3922)
    np.testing.assert_allclose(UR5E.mass, [3.761, 8.058, 2.846, 1.37, 1.3, 0.365])


def test_jacobian_matches_finite_differences() -> None:
    offset = np.array([0.0, 0.0, 0.15])
    h = 1e-6
    for q in POSES:
        jac = jacobian(q[None], offset)[0]
        base = forward(q[None])[0]
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            plus, minus = forward((q + dq)[None])[0], forward((q - dq)[None])[0]
            tip = lambda t: t[:3, 3] + t[:3, :3] @ offset  # noqa: E731
            np.testing.assert_allclose(jac[:3, j], (tip(plus) - tip(minus)) / (2 * h), atol=1e-6)
            d_rot = (plus[:3, :3] - minus[:3, :3]) / (2 * h) @ base[:3, :3].T
            omega = np.array([d_rot[2, 1], d_rot[0, 2], d_rot[1, 0]])
            np.testing.assert_allclose(jac[3:, j], omega, atol=1e-6)


def test_inverse_kinematics_round_trips_a_smooth_path() -> None:
    t = np.linspace(0.0, 2.0, 601)
    q = WIPE_SEED + 0.2 * np.sin(np.outer(t, [1.0, 0.7, 1.3, 0.9, 1.1, 1.5]))
    q_back = inverse_path(forward(q), WIPE_SEED + 0.05)
    np.testing.assert_allclose(q_back, q, atol=1e-6)
    # The one-by-one fallback (taken when the batch pass jumps) finds the same path.
    q_seq = inverse_path(forward(q), WIPE_SEED + 0.05, max_jump=0.0)
    np.testing.assert_allclose(q_seq, q, atol=1e-6)


def _lagrangian_terms(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M(q), C(q, dq)dq and g(q) from energies and COM Jacobians (no Newton-Euler)."""
    h = 1e-6

    def mass_matrix(qq: np.ndarray) -> np.ndarray:
        frames = link_transforms(qq[None])[0]
        m = np.zeros((6, 6))
        for i in range(6):
            rot, org = frames[i + 1, :3, :3], frames[i + 1, :3, 3]
            c = org + rot @ UR5E.com[i]
            jv, jw = np.zeros((3, 6)), np.zeros((3, 6))
            for j in range(i + 1):
                z, o = frames[j, :3, 2], frames[j, :3, 3]
                jv[:, j], jw[:, j] = np.cross(z, c - o), z
            inertia = rot @ np.diag(UR5E.inertia[i]) @ rot.T
            m += UR5E.mass[i] * jv.T @ jv + jw.T @ inertia @ jw
        return m

    def potential(qq: np.ndarray) -> float:
        frames = link_transforms(qq[None])[0]
        return float(sum(UR5E.mass[i] * 9.81 * (frames[i + 1, :3, 3]
                                                 + frames[i + 1, :3, :3] @ UR5E.com[i])[2]
                         for i in range(6)))

    eye = np.eye(6) * h
    dm = np.stack([(mass_matrix(q + eye[k]) - mass_matrix(q - eye[k])) / (2 * h)
                   for k in range(6)])  # dm[k] = ∂M/∂q_k
    # Christoffel: (C q̇)_i = Σ_jk (∂M_ij/∂q_k - ½ ∂M_jk/∂q_i) q̇_j q̇_k
    coriolis = (np.einsum("kij,j,k->i", dm, dq, dq)
                - 0.5 * np.einsum("ijk,j,k->i", dm, dq, dq))
    g = np.array([(potential(q + eye[k]) - potential(q - eye[k])) / (2 * h) for k in range(6)])
    return mass_matrix(q), coriolis, g


def test_rnea_matches_lagrangian_dynamics() -> None:
    for q in POSES[:3]:
        dq, ddq = RNG.normal(size=6), RNG.normal(size=6)
        m, c, g = _lagrangian_terms(q, dq)
        tau = rnea(q[None], dq[None], ddq[None])[0]
        np.testing.assert_allclose(tau, m @ ddq + c + g, atol=2e-5 * (1 + np.abs(tau).max()))


def test_gravity_torque_scale_at_wiping_pose() -> None:
    g = gravity_torque(WIPE_SEED[None])[0]
    # physics.md: ~20 N·m on shoulder and elbow at a wiping pose.
    assert 12.0 < abs(g[1]) < 30.0
    assert 10.0 < abs(g[2]) < 30.0
    assert abs(g[0]) < 1e-9


def test_payload_adds_its_static_jacobian_torque() -> None:
    payload = Payload(mass=0.2, com=(0.0, 0.0, 0.1))
    model = with_payload(UR5E, payload)
    q = POSES[:1]
    extra = gravity_torque(q, model) - gravity_torque(q)
    jac = jacobian(q, np.array(payload.com))[0]
    expected = jac[:3].T @ np.array([0.0, 0.0, payload.mass * 9.81])
    np.testing.assert_allclose(extra[0], expected, atol=1e-9)


def test_controller_feedback_cancels_a_steady_disturbance() -> None:
    from physics.params import load_regime
    from physics.robot import ControllerConfig, track

    cfg = ControllerConfig.from_params(load_regime("wood", "standard"))
    n, dt = 900, 1 / 300
    q_ref = np.tile(WIPE_SEED, (n, 1))
    contact = np.zeros((n, 6))
    contact[300:, 1] = 2.0  # a 2 N·m step of contact torque on the shoulder
    out = track(q_ref=q_ref, dq_ref=np.zeros((n, 6)), feedforward=np.zeros((n, 6)),
                contact_torque=contact, inertia=np.ones(6), cfg=cfg, dt=dt,
                rng=np.random.default_rng(0))
    # Settled: the feedback torque is -d (within the ripple), the error is small.
    assert np.median(out.tau[-150:, 1]) == pytest.approx(-2.0, abs=0.1)
    assert 0.0 < np.abs(out.tracking_error[-150:, 1]).max() < 1e-3


def test_friction_opposes_motion_and_saturates() -> None:
    from physics.robot import Friction

    fr = Friction(coulomb=np.full(6, 3.0), viscous=np.zeros(6), smoothing=0.01)
    dq = np.array([[-1.0] * 6, [0.0] * 6, [1.0] * 6])
    tau = fr.torque(dq)
    np.testing.assert_allclose(tau[0], -3.0, atol=1e-6)
    np.testing.assert_allclose(tau[1], 0.0)
    np.testing.assert_allclose(tau[2], 3.0, atol=1e-6)
