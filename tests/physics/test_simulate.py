"""Whole trials: format, determinism, UR5e limits, contact share of the torques, switches."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physics.robot import UR5E
from physics.trial import COLUMNS, JOINT_TORQUES, JOINT_VELOCITIES, check_columns, write_trial

SHORT = {"motion.duration": 6.0}  # a short trial keeps the tests fast


def test_trial_has_the_fixed_columns_and_metadata() -> None:
    from physics.simulate import simulate_trial

    trial = simulate_trial("steel", "hard", seed=3, overrides=SHORT)
    check_columns(trial.frame, require_label=True)
    assert list(trial.frame.columns[: len(COLUMNS)]) == list(COLUMNS)
    for col in ("gt_fn", "gt_ftx", "gt_fty", "gt_phase", "gt_penetration", "gt_sponge_x"):
        assert col in trial.frame.columns
    assert trial.meta["kind"] == "simulated"
    assert (trial.meta["surface"], trial.meta["tool"], trial.meta["seed"]) == ("steel", "hard", 3)
    assert trial.meta["params"]["motion.duration"] == 6.0
    assert np.isfinite(trial.frame.to_numpy(dtype=float)).all()


def test_same_seed_gives_the_same_bytes(tmp_path: Path) -> None:
    from physics.simulate import simulate_trial

    paths = [write_trial(simulate_trial("wood", "standard", seed=s, overrides=SHORT),
                         tmp_path / f"{i}.parquet") for i, s in enumerate((11, 11, 12))]
    a, b, c = (p.read_bytes() for p in paths)
    assert a == b
    assert a != c


def test_torques_and_speeds_stay_within_ur5e_limits() -> None:
    from physics.simulate import simulate_trial

    for surface, tool, seed in (("wood", "standard", 0), ("composite", "soft", 1)):
        f = simulate_trial(surface, tool, seed=seed, overrides=SHORT).frame
        assert (np.abs(f[list(JOINT_TORQUES)].to_numpy()).max(axis=0) < UR5E.torque_limit).all()
        assert (np.abs(f[list(JOINT_VELOCITIES)].to_numpy()).max(axis=0)
                < UR5E.velocity_limit).all()


def test_contact_is_a_small_modulation_of_the_torques() -> None:
    from physics.motion import PHASE
    from physics.robot import gravity_torque
    from physics.robot.arm import tool_model
    from physics.simulate import simulate_parts

    # Joint friction off so that τ - feed-forward is the feedback term alone.
    parts = simulate_parts("wood", "standard", seed=4,
                           overrides={**SHORT, "motion.target_force": 5.0},
                           effects={"joint_friction": False})
    sliding = parts.plan.kin.phase == PHASE["sliding"]
    gravity = gravity_torque(parts.arm.joints.q[sliding], tool_model(parts.params))
    contact = parts.arm.contact[sliding]
    ratio = np.median(np.abs(contact[:, 1:3]) / np.abs(gravity[:, 1:3]), axis=0)
    # physics.md: 5 N adds ~2.3 N·m to ~20 N·m of gravity on shoulder and elbow.
    assert ((ratio > 0.03) & (ratio < 0.25)).all()
    # Steady state: the commanded torque carries -Jᵀw (low-passed by the loop).
    tau = parts.trial.frame[list(JOINT_TORQUES)].to_numpy()[sliding]
    ff = parts.arm.feedforward[sliding]
    feedback = np.median((tau - ff)[:, 1:4], axis=0)
    np.testing.assert_allclose(feedback, -np.median(contact[:, 1:4], axis=0), rtol=0.15)


def test_effect_switches_change_the_torques() -> None:
    from physics.simulate import simulate_trial

    base = simulate_trial("wood", "standard", seed=2, overrides=SHORT).frame
    no_fric = simulate_trial("wood", "standard", seed=2, overrides=SHORT,
                             effects={"joint_friction": False}).frame
    no_track = simulate_trial("wood", "standard", seed=2, overrides=SHORT,
                              effects={"tracking_error": False}).frame
    tau = list(JOINT_TORQUES)
    assert np.abs(base[tau].to_numpy() - no_fric[tau].to_numpy()).max() > 0.5
    # Without tracking error the measured joints are the reference; with it they differ a bit.
    dq = np.abs(base["q2"].to_numpy() - no_track["q2"].to_numpy()).max()
    assert 0.0 < dq < 1e-2


def test_joint_speeds_match_the_wiping_scale() -> None:
    from physics.motion import PHASE
    from physics.simulate import simulate_trial

    f = simulate_trial("wood", "standard", seed=3,
                       overrides={**SHORT, "motion.speed": 0.1}).frame
    sliding = f["gt_phase"].to_numpy() == PHASE["sliding"]
    dq = np.percentile(np.abs(f.loc[sliding, list(JOINT_VELOCITIES)].to_numpy()), 90, axis=0)
    # physics.md: at 100 mm/s ~0.22 rad/s on base and wrist 3, 0.03-0.10 on shoulder/elbow.
    assert 0.15 < dq[0] < 0.35
    assert 0.15 < dq[5] < 0.40
    assert dq[1] < 0.15
    assert dq[2] < 0.15


def test_foam_loops_off_by_default_leave_a_trial_bit_identical() -> None:
    """The foam-pad loops (``sponge_loss``, ``sponge_yield``) are off by default and, off,
    leave every column of a simulated trial exactly as it was whatever their parameters."""
    from physics.params import load_regime
    from physics.simulate import simulate_trial

    p = load_regime("wood", "standard")
    assert not p.enabled("sponge_loss")
    assert not p.enabled("sponge_yield")
    base = simulate_trial("wood", "standard", seed=3, overrides=SHORT).frame
    strong = {**SHORT, "fsr.loss_factor": 0.15, "fsr.yield_force": 0.3}
    off = simulate_trial("wood", "standard", seed=3, overrides=strong,
                         effects={"sponge_loss": False, "sponge_yield": False}).frame
    assert list(off.columns) == list(base.columns)
    assert np.array_equal(off.to_numpy(dtype=float), base.to_numpy(dtype=float))
    # The FSR counts of this trial as simulated before the loops existed (parent commit
    # dcdd2ce): the off path is the old one, not merely consistent with itself.
    counts = base["fsr"].to_numpy(dtype=float)
    assert (counts.size, counts.sum(), counts.max()) == (2367, 349252.0, 310.0)
    on = simulate_trial("wood", "standard", seed=3, overrides=SHORT,
                        effects={"sponge_yield": True}).frame
    assert not np.array_equal(on["fsr"].to_numpy(), counts)
    assert np.array_equal(on["fz"].to_numpy(), base["fz"].to_numpy())  # FSR stage only
