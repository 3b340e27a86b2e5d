"""The simulator patch: the swab simulator's own switches and parameters, chosen by replay.

Output error in the simulator itself: every candidate is a replay of the recordings
(memory effects need the whole history), scored on their training blocks. Candidates per
step: the switches the nominal had off (those mapped to a named effect first), the FSR
sensitivity from the least-squares gain, and the *strength* of each switch mapped to a
named effect, fitted by a bounded one-parameter search (a coarse log grid, then golden
steps) over its regime range widened ×0.25 … ×3 — an effect added to a recording can be
stronger than the regime's estimate, and such a value is flagged ``outside_range``.
FSR-stage candidates reuse the replayed contact (``physics.replay.replay_contact``): only
the FSR is read again. The patch is what `tipforce simulate --replay FILE --patch
REPORT.json` applies.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping

import numpy as np

from physics.discrepancy.problem import Problem
from physics.discrepancy.swab_replay import (
    FSR_STAGE,
    NOISE_EFFECTS,
    Predictor,
    nominal_effects,
    parse_names,
    replay,
    switch_text,
)
from physics.trial import LABEL, Trial

__all__ = ["FSR_STAGE", "NOISE_EFFECTS", "SIMULATOR_SWITCHES", "STRENGTH", "Predictor",
           "fit_strength", "nominal_effects", "parse_names", "patch_summary", "replay",
           "simulator_patch", "switch_text"]

#: Which simulator switches can put each named effect into the replay (data, not logic:
#: the patch search tries these first, then every other switch the nominal had off).
SIMULATOR_SWITCHES: dict[str, tuple[str, ...]] = {
    # The foam's loss factor and Jenkins element (off by default) right after the chain's
    # own loop: a loop of the sponge's force that three fixed widths cannot match.
    "hysteresis": ("sponge_hysteresis", "sponge_loss", "sponge_yield", "fsr_hysteresis",
                   "surface_viscoelastic"),
    "viscoelastic_relaxation": ("sponge_relaxation", "fsr_creep", "stem_viscoelastic",
                                "surface_viscoelastic"),
    "nonlinear_stiffness": ("sponge_nonlinear",),
    "sensor_lag": ("fsr_lag", "ft_lowpass", "stem_dynamics"),
    "sensor_drift": ("fsr_drift", "ft_drift", "fsr_creep", "sponge_stiffening"),
    "coulomb_friction": ("sponge_friction", "load_dependent_friction", "stick_slip"),
    "saturation": ("fsr_saturation", "fsr_quantisation"),
    "backlash": ("fsr_play",),
    "dead_zone": ("fsr_turn_on",),
}
#: The parameter that sets each switch's strength, fitted when the switch is mapped to a
#: named effect (a real recording's nominal has every default effect on already).
STRENGTH: dict[str, str] = {
    "sponge_hysteresis": "sponge.hysteresis", "fsr_hysteresis": "fsr.hysteresis",
    "sponge_relaxation": "sponge.relax_slow", "fsr_creep": "fsr.creep",
    "sponge_nonlinear": "sponge.k3", "fsr_lag": "fsr.lag", "ft_drift": "ft.drift",
    "sponge_stiffening": "sponge.stiffening", "stem_viscoelastic": "tool.relax",
    "fsr_drift": "fsr.drift", "sponge_friction": "fsr.internal_friction",
    "fsr_saturation": "fsr.saturation", "fsr_quantisation": "fsr.adc_max",
    "fsr_play": "fsr.play_load", "fsr_turn_on": "fsr.turn_on",
    "sponge_loss": "fsr.loss_factor", "sponge_yield": "fsr.yield_force",
}
#: A second parameter (the form's width or time constant) fitted once the strength of the
#: same switch is in the patch: an effect added to a recording need not have the regime's
#: time constant or loop width.
SHAPE: dict[str, str] = {
    "sponge_hysteresis": "sponge.play_width", "fsr_hysteresis": "fsr.play_width",
    "sponge_relaxation": "sponge.tau_slow", "fsr_creep": "fsr.creep_t0",
    "sponge_friction": "fsr.friction_rate", "fsr_lag": "fsr.settle_tau",
    "sponge_loss": "fsr.loss_width", "sponge_yield": "fsr.yield_width",
}
#: Switches of the wrist F/T alone: no use for a patch of the FSR channel.
WRIST_ONLY = frozenset({"ft_drift", "ft_lowpass", "ft_noise", "ft_quantisation",
                        "tool_gravity_inertia"})
MIN_PATCH_GAIN = 0.05  # a patch step must cut the training-block RMSE by 5 %
MAX_PATCH_STEPS = 3  # e.g. a switch, its strength, then its shape
MAX_CANDIDATES = 6  # switch candidates per step
MAX_FITS = 4  # strength searches per step
PATCH_FILES = 4  # recordings the steps are chosen on (each candidate replays all of them)
MIN_GAIN_ERROR = 0.02  # FSR sensitivity errors below the part's ±2 % repeatability are noise
WIDEN = (0.25, 3.0)  # the strength search's interval: the regime range widened this much
NEAR_FLOOR = 1.15  # no strength search once a switch brings the RMSE this near the noise


def _candidates(recs: list[Trial], effects: Mapping[str, bool], overrides: Mapping[str, float],
                named: list[str], gain: float | None = None,
                ) -> list[tuple[dict[str, bool], dict[str, float]]]:
    """Return switch steps to try: switches the nominal had off, then the FSR sensitivity.

    Off switches mapped to a named effect first, then those the regime has on and the
    nominal turned off (a concealed switch is found even when the effect is misnamed).
    """
    from physics.params import parse_effects
    from physics.replay import replay_params

    p = replay_params(recs[0], overrides, parse_effects(nominal_effects(switch_text(effects))))
    defaults = replay_params(recs[0], {}, None).effects
    off = [k for k, on in sorted(p.effects.items()) if not on and k not in NOISE_EFFECTS]
    mapped = list(dict.fromkeys(s for e in named for s in SIMULATOR_SWITCHES.get(e, ())))
    # Unmapped switches only where the nominal turned off what the regime has on: a
    # switch that is off by default is a hypothesis, tried only for an effect it maps to.
    off = [k for k in off if k in mapped or defaults.get(k, False)]
    none: dict[str, float] = {}
    out: list[tuple[dict[str, bool], dict[str, float]]] = [
        ({s: True}, dict(none)) for s in [*(m for m in mapped if m in off),
                                          *(o for o in off if o not in mapped)]][:MAX_CANDIDATES]
    if gain is not None and abs(gain - 1.0) > MIN_GAIN_ERROR:
        key = "fsr.adc_per_newton"
        out.append(({}, {key: float(f"{p[key] * gain:.4g}")}))
    return out


def _strengths(recs: list[Trial], effects: Mapping[str, bool], overrides: Mapping[str, float],
               named: list[str], done: set[str], fsr: bool
               ) -> list[tuple[str, str, float, float, bool, bool]]:
    """Return (switch, parameter, low, high, log scale, on already) of the searches to run."""
    from physics.params import parse_effects
    from physics.replay import replay_params

    p = replay_params(recs[0], overrides, parse_effects(nominal_effects(switch_text(effects))))
    out = []
    # The two effects ranked first (a third named effect is usually weak physics), their
    # switches taken in turn; the wrist sensor's own switches cannot change the FSR.
    lists = [[s for s in SIMULATOR_SWITCHES.get(e, ()) if not (fsr and s in WRIST_ONLY)]
             for e in named[:2]]
    turns = [s for group in itertools.zip_longest(*lists) for s in group if s]
    for s in dict.fromkeys(turns):
        # The strength first; once it is in the patch (overrides), the shape.
        key = SHAPE.get(s, "") if STRENGTH.get(s, "") in overrides else STRENGTH.get(s, "")
        spec = p.specs.get(key)
        if spec is None or key in done:
            continue
        lo = spec.lo if spec.lo is not None else 0.25 * spec.value
        hi = spec.hi if spec.hi is not None else 4.0 * spec.value
        if lo > 0:
            out.append((s, key, WIDEN[0] * min(lo, spec.value), WIDEN[1] * max(hi, spec.value),
                        True, p.effects.get(s, False)))
        elif hi > lo:
            out.append((s, key, WIDEN[1] * lo, WIDEN[1] * hi, False, p.effects.get(s, False)))
    return out[:MAX_FITS]


def fit_strength(score: Callable[[float], float], lo: float, hi: float, log: bool,
                 coarse: int = 5, refine: int = 4) -> tuple[float, float]:
    """Return the value in [lo, hi] with the least score: a coarse grid, then golden steps."""
    fwd: Callable[[float], float] = (lambda v: float(np.log(v))) if log else (lambda v: v)
    inv: Callable[[float], float] = (lambda u: float(np.exp(u))) if log else (lambda u: u)
    seen: dict[float, float] = {}

    def at(u: float) -> float:
        if u not in seen:
            seen[u] = score(inv(u))
        return seen[u]

    grid = list(np.linspace(fwd(lo), fwd(hi), coarse))
    k = int(np.argmin([at(float(u)) for u in grid]))
    a, b = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, coarse - 1)])
    g = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(refine):
        c, d = b - g * (b - a), a + g * (b - a)
        if at(c) <= at(d):
            b = d
        else:
            a = c
    best = min(seen, key=lambda u: seen[u])
    return inv(best), seen[best]


def _noise_floor(residual: np.ndarray) -> float:
    """Return the white-noise level of a residual, from its sample-to-sample steps."""
    return float(np.median(np.abs(np.diff(residual)))) / 0.6745 / float(np.sqrt(2.0))


def simulator_patch(recs: list[Trial], prob: Problem, named: list[str], *,
                    effects: str | None, overrides: Mapping[str, float]) -> dict[str, object]:
    """Search the simulator's own switches and parameters for the missing physics.

    Steps are chosen greedily on the training blocks of at most ``PATCH_FILES`` recordings
    spread over the set (each step must cut their RMSE by ``MIN_PATCH_GAIN``); the
    held-out blocks of every recording only report the result.
    """
    from physics.params import parse_effects
    from physics.replay import PATCH_SCHEMA, replay_params

    hold = prob.holdout_mask
    y = np.concatenate([r.frame[prob.measured].to_numpy(dtype=np.float64) for r in recs])
    picks = sorted({int(k) for k in np.linspace(0, len(recs) - 1, min(PATCH_FILES, len(recs)))})
    subset = [recs[k] for k in picks]
    in_subset = np.isin(prob.file_id, picks)
    train = ~hold[in_subset]
    y_sub = y[in_subset]
    predict = Predictor(subset, prob.measured)

    def rmse(truth: np.ndarray, pred: np.ndarray, mask: np.ndarray) -> float:
        return float(np.sqrt(np.mean((truth[mask] - pred[mask]) ** 2)))

    user = parse_effects(effects)
    chosen_eff: dict[str, bool] = {}
    chosen_set: dict[str, float] = {}
    best = prob.base[in_subset]
    best_train = before_train = rmse(y_sub, best, train)
    floor = _noise_floor((y_sub - best)[train])
    tried: list[dict[str, object]] = []
    fitted: set[str] = set()
    for _ in range(MAX_PATCH_STEPS):
        if best_train <= NEAR_FLOOR * floor:
            break  # the replay is at the recording's noise: nothing left to patch
        step: tuple[float, dict[str, bool], dict[str, float], np.ndarray] | None = None

        def consider(eff: dict[str, bool], values: dict[str, float],
                     bar: float = best_train) -> float:
            nonlocal step
            text = switch_text({**user, **chosen_eff, **eff})
            pred = predict(text, {**overrides, **chosen_set, **values})
            score = rmse(y_sub, pred, train)
            if score < (1.0 - MIN_PATCH_GAIN) * bar and (step is None or score < step[0]):
                step = (score, eff, values, pred)
            return score

        gain = None
        if prob.measured == LABEL:
            b_t = best[train]
            gain = float(np.dot(y_sub[train], b_t) / max(float(np.dot(b_t, b_t)), 1e-12))
        for eff, values in _candidates(recs, {**user, **chosen_eff},
                                       {**overrides, **chosen_set}, named, gain):
            tried.append({"effects": switch_text(eff), "set": values,
                          "train_rmse": round(consider(eff, values), 6)})
        if step is None or step[0] > NEAR_FLOOR * floor:
            # Refitted each step (the last step changed what they act against), except
            # those already in the patch, whose shape is fitted instead.
            fitted = set(chosen_set)
            for switch, key, lo, hi, log, is_on in _strengths(
                    recs, {**user, **chosen_eff}, {**overrides, **chosen_set}, named, fitted,
                    prob.measured == LABEL):
                fitted.add(key)
                on: dict[str, bool] = {} if is_on else {switch: True}

                def at(v: float, on: dict[str, bool] = on, key: str = key) -> float:
                    return consider(on, {key: float(f"{v:.4g}")})

                value, score = fit_strength(at, lo, hi, log)
                tried.append({"effects": switch_text(on), "set": {key: float(f"{value:.4g}")},
                              "train_rmse": round(score, 6), "fitted": True})
        if step is None:
            break
        best_train, eff, values, best = step
        chosen_eff.update(eff)
        chosen_set.update(values)
    after = prob.base
    if chosen_eff or chosen_set:
        after = Predictor(recs, prob.measured)(switch_text({**user, **chosen_eff}),
                                              {**overrides, **chosen_set})
    p = replay_params(recs[0], {}, None)
    outside = sorted(k for k, v in chosen_set.items() if k in p.specs
                     and p.specs[k].lo is not None and p.specs[k].hi is not None
                     and not float(p.specs[k].lo or 0.0) <= v <= float(p.specs[k].hi or 0.0))
    return {
        "schema": PATCH_SCHEMA,
        "channel": prob.measured,
        "nominal": {"effects": user, "set": dict(overrides)},
        "effects": chosen_eff,
        "set": chosen_set,
        "outside_range": outside,
        "holdout_rmse_before": round(rmse(y, prob.base, hold), 6),
        "holdout_rmse_after": round(rmse(y, after, hold), 6),
        "train_rmse_before": round(before_train, 6),
        "train_rmse_after": round(best_train, 6),
        "chosen_on": [str(recs[k].meta.get("trial_id", k)) for k in picks],
        "tried": tried,
        "replays": predict.replays,
        "command": "tipforce simulate --replay FILE --patch REPORT.json --out FILE2",
    }


def patch_summary(patch: Mapping[str, object]) -> str:
    """Return the one-line human summary of a simulator patch."""
    eff = patch.get("effects", {})
    values = patch.get("set", {})
    parts = [("+" if on else "-") + str(k) for k, on in sorted(dict(eff).items())] \
        if isinstance(eff, Mapping) else []
    parts += [f"--set {k}={v:g}" for k, v in sorted(dict(values).items())] \
        if isinstance(values, Mapping) else []
    what = ", ".join(parts) if parts else "nothing (no switch or parameter helped)"
    outside = patch.get("outside_range") or []
    if isinstance(outside, list) and outside:
        what += f" ({', '.join(map(str, outside))} outside the regime's range)"
    before, after = patch.get("holdout_rmse_before"), patch.get("holdout_rmse_after")
    if isinstance(before, float | int) and isinstance(after, float | int):
        rmse = f"{before:.4g} → {after:.4g}"
    else:
        rmse = f"{before} → {after}"
    return (f" simulator patch: {what}; replay held-out RMSE {rmse} (tipforce simulate "
            "--replay FILE --patch REPORT.json --out FILE2)")
