"""Replay predicts a recorded trial's sensor channels from its joint trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from physics.trial import JOINT_POSITIONS, JOINT_TORQUES, JOINT_VELOCITIES, Trial

SHORT = {"motion.duration": 6.0}


@pytest.fixture(scope="module")
def recorded() -> Trial:
    from physics.simulate import simulate_trial

    return simulate_trial("wood", "standard", seed=21, overrides=SHORT)


def test_replay_keeps_the_joints_and_recovers_the_contact(recorded: Trial) -> None:
    from physics.replay import replay_trial

    out = replay_trial(recorded, seed=1)
    a, b = recorded.frame, out.frame
    joints = ["t", *JOINT_POSITIONS, *JOINT_VELOCITIES]
    np.testing.assert_array_equal(a[joints].to_numpy(), b[joints].to_numpy())
    assert out.meta["kind"] == "replayed"
    # Same parameters, path from the measured joints: the contact force comes back.
    fn_a, fn_b = a["gt_fn"].to_numpy(), b["gt_fn"].to_numpy()
    assert np.corrcoef(fn_a, fn_b)[0, 1] > 0.95
    assert np.abs(fn_a - fn_b).mean() < 0.1 * fn_a.max()
    tau_a, tau_b = a[list(JOINT_TORQUES)].to_numpy(), b[list(JOINT_TORQUES)].to_numpy()
    rel = np.sqrt(np.mean((tau_a - tau_b) ** 2, axis=0)) / (np.abs(tau_a).max(axis=0) + 1.0)
    assert (rel < 0.1).all()
    # Phases inferred from the path agree with the planner's on most samples.
    assert np.mean(a["gt_phase"].to_numpy() == b["gt_phase"].to_numpy()) > 0.8


def test_replay_of_a_recording_without_parameters_uses_nominal_values(recorded: Trial) -> None:
    from physics.replay import replay_trial

    bare = Trial(frame=recorded.frame[["t", *JOINT_POSITIONS, *JOINT_VELOCITIES, *JOINT_TORQUES,
                                       "fx", "fy", "fz", "mx", "my", "mz"]].copy(),
                 meta={"surface": "steel", "tool": "hard"})
    out = replay_trial(bare)
    assert out.meta["surface"] == "steel"
    assert out.frame["gt_fn"].max() > 0.0


def test_replay_says_what_is_missing(recorded: Trial) -> None:
    from physics.replay import replay_trial

    with pytest.raises(ValueError, match="surface"):
        replay_trial(Trial(frame=recorded.frame, meta={}))
