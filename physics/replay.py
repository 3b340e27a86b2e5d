"""Replay: predict a recorded trial's sensor channels from its joint trajectory.

Given q(t) (and the trial's surface and tool), the flange path follows from the forward
kinematics, the undeformed tool tip from the stem geometry, and the contact chain,
sensors and controller model from the simulator. The result keeps t, q and q̇ and
replaces τ, the wrench, the FSR and the gt_ columns with what the simulator predicts.
The sim-versus-real comparison builds on this.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from physics.interfaces import TipKinematics
from physics.motion import PHASE, MotionPlan
from physics.params import RegimeParams, load_regime
from physics.robot.arm import drive_arm, surface_offset, tool_model
from physics.robot.kinematics import forward
from physics.simulate import assemble, sensor_channels, simulator_version, streams
from physics.trial import JOINT_POSITIONS, JOINT_VELOCITIES, Trial, check_regime

SLIDE_SPEED = 0.005  # m/s: tangential tip speed above which a contact sample is sliding
VERTICAL_SPEED = 0.001  # m/s: vertical tip speed that counts as approaching/lifting


def replay_params(trial: Trial, overrides: Mapping[str, float] | None,
                  effects: Mapping[str, bool] | None) -> RegimeParams:
    """Return the regime parameters for a replay: the trial's recorded values, then overrides."""
    surface, tool = trial.surface, trial.tool
    try:
        check_regime(surface, tool)
    except ValueError as exc:
        raise ValueError(f"cannot replay: the trial's metadata names no valid regime ({exc}); "
                         "set meta['surface'] and meta['tool']") from exc
    known = load_regime(surface, tool).specs
    recorded = {k: float(v) for k, v in dict(trial.meta.get("params", {})).items() if k in known}
    recorded.update(overrides or {})
    return load_regime(surface, tool, overrides=recorded, effects=effects)


def infer_phases(kin_t: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                 impact_time: float) -> NDArray[np.int8]:
    """Return gt_phase codes inferred from the tip path alone (contact = tip below 0).

    In contact: before the first sliding sample the tool is loading, after the last one
    unloading; between them, samples slower than 90 % of the cruise speed along the
    stroke axis, with cruise samples on both sides, are reversals.
    """
    touching = position[:, 2] < 0.0
    vz = velocity[:, 2]
    phase = np.full(kin_t.size, PHASE["free_air"])
    phase[~touching & (vz < -VERTICAL_SPEED)] = PHASE["approach"]
    phase[~touching & (vz > VERTICAL_SPEED)] = PHASE["lift_off"]
    phase[touching] = PHASE["loading"]
    fast = np.flatnonzero(touching & (np.linalg.norm(velocity[:, :2], axis=1) > SLIDE_SPEED))
    if fast.size:
        phase[touching & (np.arange(kin_t.size) > fast[-1])] = PHASE["unloading"]
        block = np.zeros(kin_t.size, dtype=bool)
        block[fast[0]:fast[-1] + 1] = True
        block &= touching
        phase[block] = PHASE["sliding"]
        # The stroke axis: the dominant direction of the tangential velocity.
        v = velocity[block, :2]
        axis = np.linalg.svd(v - 0.0, full_matrices=False)[2][0]
        along = np.abs(velocity[:, :2] @ axis)
        cruise = np.flatnonzero(block & (along >= 0.9 * np.percentile(along[block], 95)))
        if cruise.size:
            slow = block & (along < 0.9 * np.percentile(along[block], 95))
            slow[: cruise[0]] = False
            slow[cruise[-1]:] = False
            phase[slow] = PHASE["reversal"]
    starts = np.flatnonzero(touching & ~np.r_[False, touching[:-1]])
    for s in starts:
        window = touching & (kin_t >= kin_t[s]) & (kin_t < kin_t[s] + impact_time)
        phase[window] = PHASE["impact"]
    return phase


def plan_from_joints(t: np.ndarray, q: np.ndarray, p: RegimeParams) -> MotionPlan:
    """Rebuild the tip kinematics and flange poses in S from a joint trajectory."""
    dt = float(np.median(np.diff(t)))
    flange = forward(q, tool_model(p))
    rotation = flange[:, :3, :3].copy()
    flange_pos = flange[:, :3, 3] - surface_offset(p)
    axis = -rotation[:, :, 2]  # tool axis u, from tip to flange
    tip = flange_pos - p["tool.stem_length"] * axis
    velocity = np.gradient(tip, dt, axis=0)
    accel = np.gradient(np.gradient(flange_pos, dt, axis=0), dt, axis=0)
    tilt = np.arccos(np.clip(axis[:, 2], -1.0, 1.0))
    heading = np.arctan2(axis[:, 1], axis[:, 0])
    phase = infer_phases(t, tip, velocity, p["motion.impact_time"])
    kin = TipKinematics(t=np.asarray(t, dtype=np.float64), position=tip, velocity=velocity,
                        tilt=tilt, tilt_axis_angle=heading, phase=phase)
    return MotionPlan(kin=kin, flange_position=flange_pos, rotation=rotation, accel=accel,
                      target_force=np.zeros(t.size), info={"replayed": True})


def replay_trial(trial: Trial, *, overrides: Mapping[str, float] | None = None,
                 effects: Mapping[str, bool] | None = None, seed: int = 0) -> Trial:
    """Return the channels the simulator predicts for a recorded trial's joint trajectory."""
    from physics.contact import simulate_contact

    frame = trial.frame
    t = frame["t"].to_numpy(dtype=np.float64)
    q = frame.loc[:, list(JOINT_POSITIONS)].to_numpy(dtype=np.float64)
    dq = frame.loc[:, list(JOINT_VELOCITIES)].to_numpy(dtype=np.float64)
    if t.size < 3:
        raise ValueError(f"cannot replay a trial of {t.size} samples; need at least 3")
    p = replay_params(trial, overrides, effects)
    rngs = streams(seed)
    plan = plan_from_joints(t, q, p)
    contact = simulate_contact(plan.kin, p, rngs["contact"])
    wrench, ft, fsr = sensor_channels(plan, contact, p, rngs)
    dt = float(np.median(np.diff(t)))
    # The recorded q is the measured trajectory already: no second tracking error on top.
    arm = drive_arm(q_ref=q, wrench=wrench, p=p, rng=rngs["arm"], dt=dt, tracking=False)
    arm.joints.q, arm.joints.dq = q, dq
    out = assemble(plan, contact, arm, ft, fsr)
    meta: dict[str, Any] = {
        **{k: v for k, v in trial.meta.items() if k not in ("params", "effects")},
        "kind": "replayed",
        "replay_of": trial.meta.get("trial_id", ""),
        "replay_seed": int(seed),
        "simulator": simulator_version(),
        "params": p.values(),
        "effects": dict(sorted(p.effects.items())),
    }
    return Trial(frame=out, meta=meta)
