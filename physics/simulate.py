"""Simulate one swabbing trial end to end: plan → contact → arm → sensors → Trial.

Every random draw comes from its own stream spawned from the trial seed (parameters,
motion, contact, arm, wrist sensor, FSR), so the same seed gives the same bytes and
switching one effect off does not reshuffle the others' noise.

The contact happens where the arm actually is. With ``tracking_error`` on, the measured
joints q = q_ref + e sit ~0.3 mm off the planned path, and e is itself driven by the
contact torque: the contact chain and the joint loop are solved together by fixed-point
iteration (each pass runs the chain on the tip path of the previous pass's measured q;
the arm is ~10x stiffer than the sponge, so a pass shrinks the change ~7x; 3–4 passes).
The sensors then read the contact along the written q, which lets ``physics.replay`` give a
simulated trial back from its joints (a contact on the plan instead put ~25 ADC of
"missing physics" into every replay).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np
import pandas as pd

from physics.interfaces import ContactResult, TipKinematics
from physics.motion import PHASE, MotionPlan, plan_trial
from physics.params import RegimeParams, load_regime
from physics.robot.arm import (
    ArmResult,
    drive_prepared,
    prepare_arm,
    solve_path,
    surface_offset,
    tool_model,
)
from physics.robot.kinematics import forward
from physics.trial import (
    JOINT_POSITIONS,
    JOINT_TORQUES,
    JOINT_VELOCITIES,
    LABEL,
    SAMPLE_RATE_HZ,
    WRENCH,
    Trial,
)

STREAMS = ("params", "motion", "contact", "arm", "wrist", "fsr")
#: Closed-loop passes of contact chain + joint loop: stop when q moves less than this (rad),
#: ~5 µm at the tip, or after MAX_PASSES. The sensors are computed on the final q whatever
#: the tolerance, so it only sets how far the torques' wrench may lag the written contact
#: (~8 mN at the tip, ~4 mN·m at the joints, under the 0.05 N·m ripple); 1e-6 costs one to
#: two more passes (sim speed 99× → 83× real time on one core).
LOOP_TOLERANCE = 1e-5
MAX_PASSES = 12


def simulator_version() -> str:
    """Return the simulator version recorded in every trial's metadata."""
    try:
        return f"tipforce-sim {version('tipforce')}"
    except PackageNotFoundError:  # running from a bare checkout
        return "tipforce-sim unknown"


def streams(seed: int) -> dict[str, np.random.Generator]:
    """Return one independent generator per simulation stage, all derived from seed."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, children, strict=True)}


def sensor_channels(plan: MotionPlan, contact: ContactResult, p: RegimeParams,
                    rngs: Mapping[str, np.random.Generator]) -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
    """Return (environment wrench at the flange in S, wrist F/T, FSR ADC) for a plan."""
    from physics import sensors

    wrench = sensors.true_tip_wrench_at_flange(plan.kin, contact, plan.rotation, p)
    ft = sensors.wrist_ft(kin=plan.kin, contact=contact, rotation=plan.rotation,
                          accel=plan.accel, params=p, rng=rngs["wrist"])
    fsr = sensors.fsr_adc(t=plan.kin.t, contact=contact, params=p, rng=rngs["fsr"],
                          indentation=plan.kin.penetration)
    return wrench, ft, fsr


def assemble(plan: MotionPlan, contact: ContactResult, arm: ArmResult, ft: np.ndarray,
             fsr: np.ndarray) -> pd.DataFrame:
    """Return the trial's sample table: the fixed columns, then the gt_ columns."""
    cols: dict[str, np.ndarray] = {"t": plan.kin.t}
    for names, values in ((JOINT_POSITIONS, arm.joints.q), (JOINT_VELOCITIES, arm.joints.dq),
                          (JOINT_TORQUES, arm.joints.tau), (WRENCH, ft)):
        cols.update({name: values[:, i] for i, name in enumerate(names)})
    cols[LABEL] = np.asarray(fsr, dtype=np.float64)
    gt: dict[str, np.ndarray] = {
        "gt_fn": contact.normal,
        "gt_ftx": contact.force[:, 0],
        "gt_fty": contact.force[:, 1],
        "gt_phase": plan.kin.phase.astype(np.int8),
        "gt_penetration": plan.kin.penetration,
        "gt_sponge_x": contact.sponge_compression,
        "gt_stem_dx": contact.stem_deflection[:, 0],
        "gt_stem_dy": contact.stem_deflection[:, 1],
        "gt_surface_x": contact.surface_deflection,
        "gt_eta": contact.load_distribution,
        "gt_target_force": plan.target_force,
    }
    for name, series in sorted(contact.extras.items()):
        key = name if name.startswith("gt_") else f"gt_{name}"
        gt.setdefault(key, np.asarray(series))
    frame = pd.DataFrame({**cols, **gt})
    return frame


def joint_path(t: np.ndarray, q: np.ndarray, p: RegimeParams, *,
               phase: np.ndarray | None = None, target_force: np.ndarray | None = None,
               info: dict[str, Any] | None = None) -> MotionPlan:
    """Return the tip kinematics and flange poses in S of a joint trajectory q (N, 6).

    The one reconstruction both the simulator (on its measured joints) and the replay (on
    a recording's) use, so that the two see the same tip path to the last bit. Without
    ``phase`` every sample is labelled free air (the replay infers its own).
    """
    t = np.asarray(t, dtype=np.float64)
    dt = float(np.median(np.diff(t)))
    flange = forward(q, tool_model(p))
    rotation = flange[:, :3, :3].copy()
    flange_pos = flange[:, :3, 3] - surface_offset(p)
    axis = -rotation[:, :, 2]  # tool axis u, from tip to flange
    # Where the tip really is: the swab may sit off the tool model's length in the gripper
    # (grip_placement; 0 by default, and x + 0.0 is x to the bit).
    tip = flange_pos - (p["tool.stem_length"] + p["tool.grip_offset"]) * axis
    velocity = np.gradient(tip, dt, axis=0)
    accel = np.gradient(np.gradient(flange_pos, dt, axis=0), dt, axis=0)
    tilt = np.arccos(np.clip(axis[:, 2], -1.0, 1.0))
    heading = np.arctan2(axis[:, 1], axis[:, 0])
    codes = (np.full(t.size, PHASE["free_air"]) if phase is None
             else np.asarray(phase, dtype=np.int8))
    kin = TipKinematics(t=t, position=tip, velocity=velocity, tilt=tilt,
                        tilt_axis_angle=heading, phase=codes)
    return MotionPlan(kin=kin, flange_position=flange_pos, rotation=rotation, accel=accel,
                      target_force=np.zeros(t.size) if target_force is None else target_force,
                      info=dict(info or {}))


@dataclass
class SimulationParts:
    """A simulated trial plus the intermediate results the report inspects."""

    trial: Trial
    params: RegimeParams
    plan: MotionPlan  # the planned path (phases, target force)
    contact: ContactResult
    arm: ArmResult
    wrench: np.ndarray  # (N, 6) environment wrench at the flange, in S
    path: MotionPlan | None = None  # where the tip went: the contact ran on this path
    passes: int = 1  # closed-loop passes of contact chain + joint loop


def close_the_loop(plan: MotionPlan, p: RegimeParams, seed: int, q_ref: np.ndarray,
                   frames: np.ndarray) -> tuple[MotionPlan, ContactResult, ArmResult, int]:
    """Solve the contact chain and the joint loop together (see the module docstring).

    Every pass draws its texture and ripple from fresh copies of the same streams, so
    only the path changes between passes. Returns the final path, the contact along it,
    the arm and the number of passes.
    """
    from physics.contact import simulate_contact
    from physics.sensors import true_tip_wrench_at_flange

    setup = prepare_arm(q_ref=q_ref, p=p, dt=1.0 / SAMPLE_RATE_HZ, frames=frames)
    path, last_q, passes = plan, None, 0
    while True:
        rngs = streams(seed)
        contact = simulate_contact(path.kin, p, rngs["contact"])
        wrench = true_tip_wrench_at_flange(path.kin, contact, path.rotation, p)
        arm = drive_prepared(setup, wrench, rngs["arm"])
        passes += 1
        if not p.enabled("tracking_error"):
            return path, contact, arm, passes  # q = q_ref: the plan is where the tip went
        q = arm.joints.q
        converged = last_q is not None and float(np.abs(q - last_q).max()) < LOOP_TOLERANCE
        path = joint_path(plan.kin.t, q, p, phase=plan.kin.phase,
                          target_force=plan.target_force, info=plan.info)
        if converged or passes >= MAX_PASSES:
            contact = simulate_contact(path.kin, p, streams(seed)["contact"])
            return path, contact, arm, passes
        last_q = q


def tare(ft: np.ndarray, seconds: float) -> np.ndarray:
    """Return the wrench with the mean of its first ``seconds`` subtracted from every channel.

    This is what a UR driver's zeroFtSensor does with the robot at rest before a trial
    (the driver zeroes on the current reading; averaging the first samples is the same up
    to sensor noise). 0 s leaves the reading as it is.
    """
    n = round(seconds * SAMPLE_RATE_HZ)
    if n <= 0:
        return ft
    return np.asarray(ft - ft[:n].mean(axis=0), dtype=np.float64)


def simulate_parts(surface: str, tool: str, *, seed: int,
                   overrides: Mapping[str, float] | None = None,
                   effects: Mapping[str, bool] | None = None,
                   trial_id: str | None = None, plan_seed: int | None = None,
                   tare_seconds: float = 0.0) -> SimulationParts:
    """Simulate one trial and keep its intermediate results.

    ``plan_seed`` set (the ``paper`` protocol): the motion plan is the regime's shared one
    (``physics.motion.shared_plan``), the same for every trial with that plan seed; only
    the trial's materials and sensor noise come from ``seed``. ``tare_seconds`` zeroes
    the wrist F/T on its first samples.
    """
    from physics.motion import shared_plan, with_plan_motion

    rngs = streams(seed)
    base = load_regime(surface, tool, overrides=overrides, effects=effects)
    p = base.draw(rngs["params"])
    if plan_seed is None:
        plan = plan_trial(p, rngs["motion"])
    else:
        p = with_plan_motion(p, base)
        plan = shared_plan(base, plan_seed)
    q_ref, frames = solve_path(plan.flange_position, plan.rotation, p)
    path, contact, arm, passes = close_the_loop(plan, p, seed, q_ref, frames)
    wrench, ft, fsr = sensor_channels(path, contact, p, rngs)
    ft = tare(ft, tare_seconds)
    frame = assemble(path, contact, arm, ft, fsr)
    meta: dict[str, Any] = {
        "kind": "simulated",
        "surface": surface,
        "tool": tool,
        "trial_id": trial_id or f"{surface}__{tool}-seed{seed}",
        "seed": int(seed),
        "simulator": simulator_version(),
        "sample_rate_hz": SAMPLE_RATE_HZ,
        "params": p.values(),
        "overrides": dict(sorted((overrides or {}).items())),
        "effects": dict(sorted(p.effects.items())),
        "plan": plan.info,
        "plan_seed": plan_seed,
        "ft_tare_seconds": float(tare_seconds),
    }
    if p.latent_values:  # the hidden causes' draws ℓ ~ N(0, 1), for analysis only
        meta["latent"] = dict(p.latent_values)
    return SimulationParts(trial=Trial(frame=frame, meta=meta), params=p, plan=plan,
                           contact=contact, arm=arm, wrench=wrench, path=path, passes=passes)


def simulate_trial(surface: str, tool: str, *, seed: int,
                   overrides: Mapping[str, float] | None = None,
                   effects: Mapping[str, bool] | None = None,
                   trial_id: str | None = None, plan_seed: int | None = None,
                   tare_seconds: float = 0.0) -> Trial:
    """Simulate one trial of a surface × tool regime; the same seed gives the same trial."""
    return simulate_parts(surface, tool, seed=seed, overrides=overrides, effects=effects,
                          trial_id=trial_id, plan_seed=plan_seed,
                          tare_seconds=tare_seconds).trial
