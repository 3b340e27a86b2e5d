"""Replay: predict a recorded trial's sensor channels from its joint trajectory.

Given q(t) (and the trial's surface and tool), the flange path follows from the forward
kinematics, the undeformed tool tip from the stem geometry, and the contact chain,
sensors and controller model from the simulator. The result keeps t, q and q̇ and
replaces τ, the wrench, the FSR and the gt_ columns with what the simulator predicts.
The sim-versus-real comparison builds on this.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from physics.motion import PHASE, MotionPlan
from physics.params import RegimeParams, load_regime
from physics.robot.arm import drive_arm
from physics.simulate import (
    assemble,
    joint_path,
    sensor_channels,
    simulator_version,
    streams,
    tare,
)
from physics.trial import JOINT_POSITIONS, JOINT_VELOCITIES, Trial, check_regime
from signals.errors import TipforceError

SLIDE_SPEED = 0.005  # m/s: tangential tip speed above which a contact sample is sliding
VERTICAL_SPEED = 0.001  # m/s: vertical tip speed that counts as approaching/lifting


def replay_params(trial: Trial, overrides: Mapping[str, float] | None,
                  effects: Mapping[str, bool] | None) -> RegimeParams:
    """Return the regime parameters for a replay: the trial's recorded values, then overrides.

    Parameters and effect switches the metadata records are taken as they are (a real
    recording records none: the regime's defaults); names this simulator does not know
    (an older version's) are skipped.
    """
    surface, tool = trial.surface, trial.tool
    try:
        check_regime(surface, tool)
    except ValueError as exc:
        raise ValueError(f"cannot replay: the trial's metadata names no valid regime ({exc}); "
                         "set meta['surface'] and meta['tool']") from exc
    base = load_regime(surface, tool)
    recorded = {k: float(v) for k, v in dict(trial.meta.get("params", {})).items()
                if k in base.specs}
    recorded.update(overrides or {})
    switches = {k: bool(v) for k, v in dict(trial.meta.get("effects", {})).items()
                if k in base.effects}
    switches.update(effects or {})
    return load_regime(surface, tool, overrides=recorded, effects=switches)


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
    plan = joint_path(t, q, p, info={"replayed": True})
    kin = plan.kin
    kin.phase = infer_phases(kin.t, kin.position, kin.velocity, p["motion.impact_time"])
    return plan


def recorded_seed(trial: Trial) -> int:
    """Return the seed a simulated trial was written with (0 for a recording without one)."""
    try:
        return int(trial.meta.get("seed", 0))
    except (TypeError, ValueError):
        return 0


def tare_seconds(trial: Trial) -> float:
    """Return how long the recording's F/T was zeroed on at its start, s (0: never)."""
    try:
        return max(float(trial.meta.get("ft_tare_seconds", 0.0) or 0.0), 0.0)
    except (TypeError, ValueError):
        return 0.0


def replay_trial(trial: Trial, *, overrides: Mapping[str, float] | None = None,
                 effects: Mapping[str, bool] | None = None, seed: int | None = None) -> Trial:
    """Return the channels the simulator predicts for a recorded trial's joint trajectory.

    The parameters and effect switches are the trial's recorded ones (then ``overrides``
    and ``effects``), and the random streams (texture, F/T drift and noise, FSR noise)
    are the recorded seed's unless ``seed`` is given: a trial that ``tipforce simulate``
    wrote comes back bit for bit (tests/physics/test_replay_faithful.py).
    """
    from physics.contact import simulate_contact

    frame = trial.frame
    t = frame["t"].to_numpy(dtype=np.float64)
    q = frame.loc[:, list(JOINT_POSITIONS)].to_numpy(dtype=np.float64)
    dq = frame.loc[:, list(JOINT_VELOCITIES)].to_numpy(dtype=np.float64)
    if t.size < 3:
        raise ValueError(f"cannot replay a trial of {t.size} samples; need at least 3")
    p = replay_params(trial, overrides, effects)
    used_seed = recorded_seed(trial) if seed is None else int(seed)
    rngs = streams(used_seed)
    plan = plan_from_joints(t, q, p)
    contact = simulate_contact(plan.kin, p, rngs["contact"])
    wrench, ft, fsr = sensor_channels(plan, contact, p, rngs)
    ft = tare(ft, tare_seconds(trial))  # zeroed as the recording's F/T was
    dt = float(np.median(np.diff(t)))
    # The recorded q is the measured trajectory already: no second tracking error on top.
    arm = drive_arm(q_ref=q, wrench=wrench, p=p, rng=rngs["arm"], dt=dt, tracking=False)
    arm.joints.q, arm.joints.dq = q, dq
    out = assemble(plan, contact, arm, ft, fsr)
    meta: dict[str, Any] = {
        **{k: v for k, v in trial.meta.items() if k not in ("params", "effects")},
        "kind": "replayed",
        "replay_of": trial.meta.get("trial_id", ""),
        "replay_seed": used_seed,
        "simulator": simulator_version(),
        "params": p.values(),
        "effects": dict(sorted(p.effects.items())),
    }
    return Trial(frame=out, meta=meta)


@dataclass(frozen=True)
class ContactReplay:
    """A replay's contact, kept so that the FSR can be read again with other parameters."""

    t: np.ndarray
    contact: Any  # physics.interfaces.ContactResult
    indentation: np.ndarray | None = None  # the tip's commanded penetration (foam loops)


def replay_contact(trial: Trial, *, overrides: Mapping[str, float] | None = None,
                   effects: Mapping[str, bool] | None = None) -> ContactReplay:
    """Return the contact a replay of the trial computes (kinematics and contact chain).

    The FSR stage (``fsr_adc``) reads the normal force, the load distribution and the
    commanded indentation (kept here for the foam-pad loops) only, so a simulator patch
    that changes FSR parameters alone reuses this instead of a full replay.
    """
    from physics.contact import simulate_contact

    frame = trial.frame
    t = frame["t"].to_numpy(dtype=np.float64)
    q = frame.loc[:, list(JOINT_POSITIONS)].to_numpy(dtype=np.float64)
    p = replay_params(trial, overrides, effects)
    rngs = streams(recorded_seed(trial))
    plan = plan_from_joints(t, q, p)
    return ContactReplay(t=plan.kin.t, contact=simulate_contact(plan.kin, p, rngs["contact"]),
                         indentation=plan.kin.penetration)


def replay_fsr(trial: Trial, state: ContactReplay, *, overrides: Mapping[str, float] | None,
               effects: Mapping[str, bool] | None) -> np.ndarray:
    """Return the FSR reading of a replayed contact with the given parameters and switches.

    Equal to the full replay's ``fsr`` column when ``fsr_noise`` is off (the noise draw is
    then multiplied by zero, whatever the stream).
    """
    from physics.sensors import fsr_adc

    p = replay_params(trial, overrides, effects)
    return fsr_adc(t=state.t, contact=state.contact, params=p, rng=np.random.default_rng(0),
                   indentation=state.indentation)


PATCH_SCHEMA = "tipforce.simulator_patch/1"


class PatchError(TipforceError, ValueError):
    """A --patch file that holds no usable simulator patch; the message says what is wrong."""


@dataclass(frozen=True)
class SimulatorPatch:
    """Effect switches and parameter values that add missing physics to a replay.

    ``nominal_*`` are the ``--effects``/``--set`` the diagnosis replayed with; ``effects``
    and ``values`` are what the diagnosis added. Applied in that order, then the patch
    wins over anything given on the command line (it is the point of ``--patch``).
    """

    effects: Mapping[str, bool]
    values: Mapping[str, float]
    nominal_effects: Mapping[str, bool]
    nominal_values: Mapping[str, float]

    def switches(self, extra: Mapping[str, bool] | None = None) -> dict[str, bool]:
        """Return the replay's effect switches: nominal, then ``extra``, then the patch."""
        return {**self.nominal_effects, **(extra or {}), **self.effects}

    def parameters(self, extra: Mapping[str, float] | None = None) -> dict[str, float]:
        """Return the replay's parameter overrides: nominal, then ``extra``, then the patch."""
        return {**self.nominal_values, **(extra or {}), **self.values}

    def describe(self) -> str:
        """Return the patch as --effects/--set text."""
        parts = [("+" if on else "-") + name for name, on in sorted(self.effects.items())]
        parts += [f"{k}={v:g}" for k, v in sorted(self.values.items())]
        return ", ".join(parts) or "nothing to add"


def _mapping(doc: Mapping[str, Any], key: str, kind: type, where: str) -> dict[str, Any]:
    raw = doc.get(key, {})
    if not isinstance(raw, Mapping):
        raise PatchError(f"{where}: {key!r} must be an object, got {type(raw).__name__}")
    out: dict[str, Any] = {}
    for name, value in raw.items():
        if kind is bool and not isinstance(value, bool):
            raise PatchError(f"{where}: {key}.{name} must be true or false, got {value!r}")
        if kind is float and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise PatchError(f"{where}: {key}.{name} must be a number, got {value!r}")
        out[str(name)] = kind(value)
    return out


def parse_patch(doc: Mapping[str, Any], where: str = "patch") -> SimulatorPatch:
    """Read a simulator patch from a REPORT.json document or a bare patch object."""
    body = doc.get("simulator_patch", doc)
    if not isinstance(body, Mapping) or body.get("schema") != PATCH_SCHEMA:
        got = body.get("schema") if isinstance(body, Mapping) else type(body).__name__
        raise PatchError(f"{where}: no simulator patch (expected 'simulator_patch' with schema "
                         f"{PATCH_SCHEMA!r}, got {got!r}); only `tipforce diagnose --nominal "
                         "swab` reports carry one")
    nominal = body.get("nominal", {})
    if not isinstance(nominal, Mapping):
        raise PatchError(f"{where}: 'nominal' must be an object")
    return SimulatorPatch(effects=_mapping(body, "effects", bool, where),
                          values=_mapping(body, "set", float, where),
                          nominal_effects=_mapping(nominal, "effects", bool, where + " nominal"),
                          nominal_values=_mapping(nominal, "set", float, where + " nominal"))


def read_patch(path: Path) -> SimulatorPatch:
    """Read the simulator patch of a ``tipforce diagnose --nominal swab`` REPORT.json."""
    try:
        doc = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise PatchError(f"{path}: not JSON ({exc})") from exc
    if not isinstance(doc, Mapping):
        raise PatchError(f"{path}: expected a JSON object, got {type(doc).__name__}")
    return parse_patch(doc, str(path))
