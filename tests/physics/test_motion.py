"""Motion planning: per-trial variation within the published ranges, phases, tool pose."""

from __future__ import annotations

import numpy as np
import pytest

from physics.interfaces import PHASES
from physics.motion import plan_trial, tool_rotation
from physics.params import RegimeParams, load_regime


@pytest.fixture
def params() -> RegimeParams:
    return load_regime("wood", "standard")


def test_tool_rotation_leans_the_tool_axis_by_the_tilt() -> None:
    tilt, heading = np.deg2rad(30.0), 0.4
    rot = tool_rotation(tilt, heading)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    u = -rot[:, 2]  # tool axis from the tip up to the flange
    assert np.degrees(np.arccos(u[2])) == pytest.approx(30.0)
    assert np.arctan2(u[1], u[0]) == pytest.approx(heading)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_plans_stay_in_the_published_ranges(params: RegimeParams, seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = params.draw(rng)
    plan = plan_trial(p, rng)
    kin = plan.kin
    assert np.allclose(np.diff(kin.t), 1 / 300)
    assert 9.0 <= kin.t[-1] <= 21.0
    assert 20.0 <= np.degrees(kin.tilt[0]) <= 45.0
    sliding = kin.phase == PHASES.index("sliding")
    speed = np.linalg.norm(kin.velocity[sliding, :2], axis=1)
    assert speed.max() == pytest.approx(p["motion.speed"], rel=0.05)
    assert 0.03 * 0.95 <= speed.max() <= 0.15 * 1.05
    assert plan.target_force.max() <= 5.0 * 1.21
    assert plan.info["n_strokes"] >= 2
    # The swept area stays inside a 25 × 25 cm template.
    assert np.ptp(kin.position[:, 0]) <= 0.25 + 1e-9
    assert np.ptp(kin.position[:, 1]) <= 0.25 + 0.01
    # The flange sits one stem length up the tool axis from the tip.
    lever = np.linalg.norm(plan.flange_position - kin.position, axis=1)
    np.testing.assert_allclose(lever, p["tool.stem_length"])


def test_phases_follow_the_swabbing_sequence(params: RegimeParams) -> None:
    rng = np.random.default_rng(5)
    plan = plan_trial(params.draw(rng), rng)
    phase = plan.kin.phase
    runs = [PHASES[c] for i, c in enumerate(phase) if i == 0 or phase[i - 1] != c]
    assert runs[:5] == ["free_air", "approach", "impact", "loading", "sliding"]
    assert runs[-3:] == ["unloading", "lift_off", "free_air"]
    assert "reversal" in runs
    # In contact exactly when the undeformed tip is below the surface.
    touching = plan.kin.penetration > 0
    contact_phases = {PHASES.index(n) for n in ("impact", "loading", "sliding", "reversal",
                                                 "unloading")}
    assert set(np.unique(phase[touching])) <= contact_phases


def test_depth_modulation_switch() -> None:
    off = load_regime("wood", "standard", effects={"depth_modulation": False})
    rng = np.random.default_rng(1)
    plan = plan_trial(off.draw(rng), rng)
    sliding = plan.kin.phase == PHASES.index("sliding")
    assert np.ptp(plan.target_force[sliding]) < 1e-9


def test_swept_area_stays_in_front_of_the_robot(params: RegimeParams) -> None:
    for seed in range(30):
        rng = np.random.default_rng(100 + seed)
        p = params.draw(rng)
        plan = plan_trial(p, rng)
        centre = np.array([p["robot.template_x"] + p["motion.start_x"],
                           p["robot.template_y"] + p["motion.start_y"]])
        # Centred on the template (± half of 25 cm), never folding in toward the base.
        assert np.abs(plan.kin.position[:, :2] - centre).max() <= 0.5 * 0.25 + 0.01
        assert np.linalg.norm(plan.kin.position[:, :2], axis=1).min() > 0.28
