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
from physics.interfaces import PHASES
from physics.trial import FEATURES, LABEL, Trial, read_trial

if TYPE_CHECKING:
    from physics.discrepancy.diagnose import Diagnosis

#: Sensor-noise switches turned off in the nominal replay unless --effects names them.
NOISE_EFFECTS = ("fsr_noise", "ft_noise")
#: Channels compared besides the measured one (torques and the wrist wrench).
COMPARED = (*FEATURES[12:], LABEL)


def replay(trial: Trial, *, effects: str | None, overrides: Mapping[str, float],
           seed: int | None = None) -> Trial:
    """Replay a recorded trial through the simulator with the given effect switches.

    Without ``seed`` the recording's own seed is used (a simulated trial's texture and
    F/T drift come back; a real recording has none and gets seed 0).
    """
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


#: Which simulator switches can put each named effect into the replay (data, not logic:
#: the patch search tries these first, then every other switch the nominal had off).
SIMULATOR_SWITCHES: dict[str, tuple[str, ...]] = {
    "hysteresis": ("sponge_hysteresis", "fsr_hysteresis", "surface_viscoelastic"),
    "viscoelastic_relaxation": ("sponge_relaxation", "fsr_creep", "stem_viscoelastic",
                                "surface_viscoelastic"),
    "nonlinear_stiffness": ("sponge_nonlinear",),
    "sensor_lag": ("fsr_lag", "ft_lowpass", "stem_dynamics"),
    "sensor_drift": ("ft_drift", "fsr_creep", "sponge_stiffening"),
    "coulomb_friction": ("load_dependent_friction", "stick_slip"),
    "saturation": ("fsr_quantisation",),
}
#: The parameter that sets each switch's strength, scanned over its range when the
#: switch is on already (a real recording's nominal has every effect on).
STRENGTH: dict[str, str] = {
    "sponge_hysteresis": "sponge.hysteresis", "fsr_hysteresis": "fsr.hysteresis",
    "sponge_relaxation": "sponge.relax_slow", "fsr_creep": "fsr.creep",
    "sponge_nonlinear": "sponge.k3", "fsr_lag": "fsr.lag", "ft_drift": "ft.drift",
    "sponge_stiffening": "sponge.stiffening", "stem_viscoelastic": "tool.relax",
}
MIN_PATCH_GAIN = 0.05  # a patch step must cut the training-block RMSE by 5 %
MAX_PATCH_STEPS = 2
MAX_CANDIDATES = 6  # candidates per step
PATCH_FILES = 4  # recordings the steps are chosen on (each candidate replays all of them)
MIN_GAIN_ERROR = 0.02  # FSR sensitivity errors below the part's ±2 % repeatability are noise


def _switch_text(switches: Mapping[str, bool]) -> str:
    return ",".join(("+" if on else "-") + k for k, on in sorted(switches.items()))


def _predict(recs: list[Trial], measured: str, effects: str | None,
             overrides: Mapping[str, float]) -> np.ndarray:
    """Return the stacked noise-free replay of the measured channel."""
    return np.concatenate([
        replay(r, effects=nominal_effects(effects), overrides=overrides)
        .frame[measured].to_numpy(dtype=np.float64) for r in recs])


def _candidates(recs: list[Trial], effects: Mapping[str, bool], overrides: Mapping[str, float],
                named: list[str], gain: float | None = None,
                ) -> list[tuple[dict[str, bool], dict[str, float]]]:
    """Return patch steps to try, most specific first.

    Switches the nominal had off (those mapped to a named effect first), then the strength
    of switches mapped to a named effect over their range, then, for the FSR, its
    sensitivity scaled by the least-squares gain of recording over replay.
    """
    from physics.params import parse_effects
    from physics.replay import replay_params

    p = replay_params(recs[0], overrides, parse_effects(nominal_effects(_switch_text(effects))))
    off = [k for k, on in sorted(p.effects.items()) if not on and k not in NOISE_EFFECTS]
    mapped = list(dict.fromkeys(s for e in named for s in SIMULATOR_SWITCHES.get(e, ())))
    out: list[tuple[dict[str, bool], dict[str, float]]] = [
        ({s: True}, {}) for s in [*(m for m in mapped if m in off),
                                  *(o for o in off if o not in mapped)]]
    for s in mapped:
        spec = p.specs.get(STRENGTH.get(s, ""))
        if s in off or spec is None or spec.lo is None or spec.hi is None:
            continue
        out += [({}, {STRENGTH[s]: float(v)}) for v in (spec.lo, spec.hi)
                if abs(v - spec.value) > 1e-9 * max(1.0, abs(spec.value))]
    if gain is not None and abs(gain - 1.0) > MIN_GAIN_ERROR:
        key = "fsr.adc_per_newton"
        out.append(({}, {key: float(p[key] * gain)}))
    return out[:MAX_CANDIDATES]


def simulator_patch(recs: list[Trial], prob: Problem, named: list[str], *,
                    effects: str | None, overrides: Mapping[str, float]) -> dict[str, object]:
    """Search the simulator's own switches and parameters for the missing physics.

    Output error in the simulator itself: every candidate is a full replay (memory
    effects need the whole history). Steps are chosen greedily on the training blocks of
    at most ``PATCH_FILES`` recordings spread over the set (each step must cut their RMSE
    by ``MIN_PATCH_GAIN``); the held-out blocks of every recording only report the result.
    The patch is what ``tipforce simulate --replay FILE --patch REPORT.json`` applies.
    """
    from physics.params import parse_effects
    from physics.replay import PATCH_SCHEMA

    hold = prob.holdout_mask
    y = np.concatenate([r.frame[prob.measured].to_numpy(dtype=np.float64) for r in recs])
    picks = sorted({int(k) for k in np.linspace(0, len(recs) - 1, min(PATCH_FILES, len(recs)))})
    subset = [recs[k] for k in picks]
    in_subset = np.isin(prob.file_id, picks)
    train = ~hold[in_subset]
    y_sub = y[in_subset]

    def rmse(truth: np.ndarray, pred: np.ndarray, mask: np.ndarray) -> float:
        return float(np.sqrt(np.mean((truth[mask] - pred[mask]) ** 2)))

    user = parse_effects(effects)
    chosen_eff: dict[str, bool] = {}
    chosen_set: dict[str, float] = {}
    best = prob.base[in_subset]
    best_train = before_train = rmse(y_sub, best, train)
    tried: list[dict[str, object]] = []
    for _ in range(MAX_PATCH_STEPS):
        step = None
        gain = None
        if prob.measured == LABEL:
            b_t = best[train]
            gain = float(np.dot(y_sub[train], b_t) / max(float(np.dot(b_t, b_t)), 1e-12))
        for eff, values in _candidates(recs, {**user, **chosen_eff},
                                       {**overrides, **chosen_set}, named, gain):
            text = _switch_text({**user, **chosen_eff, **eff})
            pred = _predict(subset, prob.measured, text, {**overrides, **chosen_set, **values})
            score = rmse(y_sub, pred, train)
            tried.append({"effects": _switch_text(eff), "set": values,
                          "train_rmse": round(score, 6)})
            if score < (1.0 - MIN_PATCH_GAIN) * best_train and (step is None or score < step[0]):
                step = (score, eff, values, pred)
        if step is None:
            break
        best_train, eff, values, best = step
        chosen_eff.update(eff)
        chosen_set.update(values)
    after = prob.base
    if chosen_eff or chosen_set:
        after = _predict(recs, prob.measured, _switch_text({**user, **chosen_eff}),
                         {**overrides, **chosen_set})
    return {
        "schema": PATCH_SCHEMA,
        "channel": prob.measured,
        "nominal": {"effects": user, "set": dict(overrides)},
        "effects": chosen_eff,
        "set": chosen_set,
        "holdout_rmse_before": round(rmse(y, prob.base, hold), 6),
        "holdout_rmse_after": round(rmse(y, after, hold), 6),
        "train_rmse_before": round(before_train, 6),
        "train_rmse_after": round(best_train, 6),
        "chosen_on": [str(recs[k].meta.get("trial_id", k)) for k in picks],
        "tried": tried,
        "command": "tipforce simulate --replay FILE --patch REPORT.json --out FILE2",
    }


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


def patch_summary(patch: Mapping[str, object]) -> str:
    """Return the one-line human summary of a simulator patch."""
    eff = patch.get("effects", {})
    values = patch.get("set", {})
    parts = [("+" if on else "-") + str(k) for k, on in sorted(dict(eff).items())] \
        if isinstance(eff, Mapping) else []
    parts += [f"--set {k}={v:g}" for k, v in sorted(dict(values).items())] \
        if isinstance(values, Mapping) else []
    what = ", ".join(parts) if parts else "nothing (no switch or parameter helped)"
    before, after = patch.get("holdout_rmse_before"), patch.get("holdout_rmse_after")
    if isinstance(before, float | int) and isinstance(after, float | int):
        rmse = f"{before:.4g} → {after:.4g}"
    else:
        rmse = f"{before} → {after}"
    return (f" simulator patch: {what}; replay held-out RMSE {rmse} (tipforce simulate "
            "--replay FILE --patch REPORT.json --out FILE2)")
