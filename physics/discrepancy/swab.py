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
from typing import TYPE_CHECKING

import numpy as np

from physics.discrepancy.problem import DiagnosisError, Problem, Terms, make_blocks
from physics.discrepancy.select import SelectConfig
from physics.discrepancy.signals import savgol_derivatives
from physics.discrepancy.swab_patch import (
    NOISE_EFFECTS,
    SIMULATOR_SWITCHES,
    STRENGTH,
    nominal_effects,
    parse_names,
    patch_summary,
    replay,
    simulator_patch,
)
from physics.interfaces import PHASES
from physics.trial import FEATURES, LABEL, Trial, read_trial

if TYPE_CHECKING:
    from physics.discrepancy.diagnose import Diagnosis

# The patch search and the replay helpers live in swab_patch.py; re-exported here, where
# effects are mapped to simulator switches (docs/architecture.md, "How to add an effect").
__all__ = ["COMPARED", "NOISE_EFFECTS", "SIMULATOR_SWITCHES", "STRENGTH", "diagnose_swab",
           "nominal_effects", "parse_names", "patch_summary", "replay", "simulator_patch",
           "swab_problem"]

#: Channels compared besides the measured one (torques and the wrist wrench).
COMPARED = (*FEATURES[12:], LABEL)


def swab_problem(paths: list[Path], *, measured: str, holdout: float, effects: str | None,
                 overrides: Mapping[str, float],
                 trials: list[Trial] | None = None) -> tuple[Problem, list[dict[str, float | str]]]:
    """Replay every recording and stack the measured channel against its prediction."""
    recs = trials if trials is not None else [read_trial(p) for p in paths]
    names = [p.name for p in paths] if len(paths) == len(recs) else [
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


def diagnose_swab(paths: list[Path], *, measured: str, holdout: float, effects: str | None,
                  overrides: Mapping[str, float], trials: list[Trial] | None = None,
                  config: SelectConfig | None = None, patch: bool = True) -> Diagnosis:
    """Diagnose recordings against the swab replay and search the simulator patch.

    The patch (``Diagnosis.patch``, REPORT.json ``simulator_patch``) starts from the
    effects the diagnosis named, in rank order; a diagnosis of ``none`` searches nothing
    unless the nominal had switches off.
    """
    from physics.discrepancy.diagnose import diagnose_problem

    recs = trials if trials is not None else [read_trial(p) for p in paths]
    prob, channels = swab_problem(paths, measured=measured, holdout=holdout, effects=effects,
                                  overrides=overrides, trials=recs)
    d = diagnose_problem(prob, config, extra_channels=channels)
    if patch:
        named = [f.effect for f in d.findings if f.effect != "none"]
        d.patch = simulator_patch(recs, prob, named, effects=effects, overrides=overrides)
    return d
