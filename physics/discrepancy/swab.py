"""The ``swab`` nominal: the simulator replaying each recording's joint motion.

The replay (``physics.replay.replay_trial``) predicts every sensor channel from q(t) and
the recording's surface and tool, with ``--effects``/``--set`` as in ``tipforce simulate``.
The measured channel's prediction is the fixed nominal; its gain and offset are the
nominal parameters that ``parameter_error`` may refit. The banks see the replayed tip
penetration as the deformation, the replayed normal force as the load and the replayed
phase labels.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from physics.discrepancy.problem import DiagnosisError, Problem, Terms, make_blocks
from physics.discrepancy.signals import savgol_derivatives
from physics.interfaces import PHASES
from physics.trial import FEATURES, LABEL, Trial, read_trial

#: Sensor-noise switches turned off in the nominal replay unless --effects names them.
NOISE_EFFECTS = ("fsr_noise", "ft_noise")
#: Channels compared besides the measured one (torques and the wrist wrench).
COMPARED = (*FEATURES[12:], LABEL)


def replay(trial: Trial, *, effects: str | None, overrides: Mapping[str, float],
           seed: int = 0) -> Trial:
    """Replay a recorded trial through the simulator with the given effect switches."""
    from physics.params import parse_effects
    from physics.replay import replay_trial

    return replay_trial(trial, overrides=dict(overrides), effects=parse_effects(effects),
                        seed=seed)


def nominal_effects(effects: str | None) -> str:
    """Return the switches of the nominal replay: sensor noise off unless named explicitly.

    A prediction carries no noise of its own; left in, the diagnosis would find that
    low-passing the prediction "helps" by averaging the replay's noise away.
    """
    named = parse_names(effects)
    quiet = [f"-{e}" for e in NOISE_EFFECTS if e not in named]
    return ",".join([*(effects or "").split(","), *quiet]).strip(",")


def parse_names(effects: str | None) -> set[str]:
    """Return the effect names an ``--effects`` string mentions."""
    return {tok.strip().lstrip("+-") for tok in (effects or "").split(",") if tok.strip()}


def swab_problem(paths: list[Path], *, measured: str, holdout: float, effects: str | None,
                 overrides: Mapping[str, float],
                 trials: list[Trial] | None = None) -> tuple[Problem, list[dict[str, float | str]]]:
    """Replay every recording and stack the measured channel against its prediction."""
    recs = trials if trials is not None else [read_trial(p) for p in paths]
    names = [p.name for p in paths] if trials is None else [
        str(t.meta.get("trial_id", f"trial{i}")) for i, t in enumerate(recs)]
    ys, base, pen, fn, phase, ts = [], [], [], [], [], []
    sq: dict[str, list[float]] = {}
    for name, rec in zip(names, recs, strict=True):
        if measured not in rec.frame.columns or not rec.frame[measured].notna().all():
            raise DiagnosisError(f"{name}: no complete {measured!r} column to diagnose; "
                                 f"pass --measured with one of {list(COMPARED)}")
        try:
            sim = replay(rec, effects=nominal_effects(effects), overrides=overrides)
        except ValueError as exc:
            raise DiagnosisError(f"{name}: cannot replay ({exc})") from exc
        ys.append(rec.frame[measured].to_numpy(dtype=np.float64))
        base.append(sim.frame[measured].to_numpy(dtype=np.float64))
        pen.append(sim.frame.get("gt_penetration", sim.frame["gt_fn"]).to_numpy(np.float64))
        fn.append(sim.frame["gt_fn"].to_numpy(dtype=np.float64))
        codes = sim.frame["gt_phase"].to_numpy(dtype=np.int64)
        phase.append(np.asarray(PHASES, dtype=str)[np.clip(codes, 0, len(PHASES) - 1)])
        t = rec.frame["t"].to_numpy(dtype=np.float64)
        ts.append(t - t[0])
        for ch in COMPARED:
            if ch in rec.frame.columns and ch in sim.frame.columns:
                d = rec.frame[ch].to_numpy(np.float64) - sim.frame[ch].to_numpy(np.float64)
                sq.setdefault(ch, []).extend((d[np.isfinite(d)] ** 2).tolist())
    dt = float(np.median(np.diff(ts[0])))
    block, hold, train, fold = make_blocks([len(y) for y in ys], holdout)
    window = 11  # the replay's penetration is smooth; ~35 ms at 300 Hz
    kin = [savgol_derivatives(p, dt, window) for p in pen]
    y, b = np.concatenate(ys), np.concatenate(base)
    n = len(y)
    prob = Problem(
        files=names, file_id=np.concatenate([np.full(len(v), i) for i, v in enumerate(ys)]),
        t=np.concatenate(ts), dt=dt, y=y, base=b, free=Terms.empty(n),
        refit=Terms(["gain", "offset"], np.column_stack([b, np.ones(n)]),
                    {"gain": 1.0, "offset": 0.0}),
        x=np.concatenate([k[0] for k in kin]), v=np.concatenate([k[1] for k in kin]),
        a=np.concatenate([k[2] for k in kin]), normal=np.concatenate(fn),
        phase=np.concatenate(phase), block=block, holdout_blocks=hold, train_blocks=train,
        fold=fold, measured=measured, motion="replayed penetration", nominal_kind="swab",
        nominal_parameters={"gain": 1.0, "offset": 0.0, **dict(overrides)}, window=window)
    others: list[dict[str, float | str]] = [
        {"name": ch, "rmse": float(np.sqrt(np.mean(v)))} for ch, v in sq.items()
        if ch != measured and v]
    return prob, sorted(others, key=lambda c: str(c["name"]))
