"""Simulate one swabbing trial end to end: plan → contact → arm → sensors → Trial.

Every random draw comes from its own stream spawned from the trial seed (parameters,
motion, contact, arm, wrist sensor, FSR), so the same seed gives the same bytes and
switching one effect off does not reshuffle the others' noise.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np
import pandas as pd

from physics.interfaces import ContactResult
from physics.motion import MotionPlan, plan_trial
from physics.params import RegimeParams, load_regime
from physics.robot.arm import ArmResult, drive_arm, solve_path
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
    fsr = sensors.fsr_adc(t=plan.kin.t, contact=contact, params=p, rng=rngs["fsr"])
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


@dataclass
class SimulationParts:
    """A simulated trial plus the intermediate results the report inspects."""

    trial: Trial
    params: RegimeParams
    plan: MotionPlan
    contact: ContactResult
    arm: ArmResult
    wrench: np.ndarray  # (N, 6) environment wrench at the flange, in S


def simulate_parts(surface: str, tool: str, *, seed: int,
                   overrides: Mapping[str, float] | None = None,
                   effects: Mapping[str, bool] | None = None,
                   trial_id: str | None = None) -> SimulationParts:
    """Simulate one trial and keep its intermediate results."""
    from physics.contact import simulate_contact

    rngs = streams(seed)
    p = load_regime(surface, tool, overrides=overrides, effects=effects).draw(rngs["params"])
    plan = plan_trial(p, rngs["motion"])
    contact = simulate_contact(plan.kin, p, rngs["contact"])
    wrench, ft, fsr = sensor_channels(plan, contact, p, rngs)
    q_ref, frames = solve_path(plan.flange_position, plan.rotation, p)
    arm = drive_arm(q_ref=q_ref, wrench=wrench, p=p, rng=rngs["arm"],
                    dt=1.0 / SAMPLE_RATE_HZ, frames=frames)
    frame = assemble(plan, contact, arm, ft, fsr)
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
    }
    return SimulationParts(trial=Trial(frame=frame, meta=meta), params=p, plan=plan,
                           contact=contact, arm=arm, wrench=wrench)


def simulate_trial(surface: str, tool: str, *, seed: int,
                   overrides: Mapping[str, float] | None = None,
                   effects: Mapping[str, bool] | None = None,
                   trial_id: str | None = None) -> Trial:
    """Simulate one trial of a surface × tool regime; the same seed gives the same trial."""
    return simulate_parts(surface, tool, seed=seed, overrides=overrides, effects=effects,
                          trial_id=trial_id).trial
