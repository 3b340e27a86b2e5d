"""Calibrate the swab simulator to a few recordings: its parameters, then what it lacks.

Two steps on the support recordings, each held against a **twin**: recordings of the
nominal simulator itself, under the same protocol, written in the public trial format
(the recorded channels and the regime only, as a lab's files are). A recording without
per-trial metadata is replayed with the regime's nominal values, while every real trial
has its own sponge, water and grip; that alone leaves a residual which the parameter fit
and the diagnosis would otherwise take for missing physics (measured: a nominal twin's
replay error halves with a stiffer cubic term and less stiffening, which is the spread
of the per-trial draws, not physics). So:

1. **Physical parameters** (``physics.discrepancy.parameters``): a value is kept when it
   cuts the multi-channel replay score by what the same search gains on the twin plus
   ``MIN_GAIN``.
2. **Missing effects** (``tipforce diagnose --nominal swab`` with the kept values as the
   nominal): an effect named for the recordings counts only if the twin's diagnosis does
   not name it too and a kept step of the simulator patch is one of the simulator's
   forms of it (``SIMULATOR_SWITCHES``: the FSR's lag for ``sensor_lag``), else it is
   listed as uncertain (measured: the diagnosis names ``backlash`` on steel now and then,
   nominal twin or not, at confidence 0.4-0.85, and no patch step for it helps); a step
   of the simulator patch is dropped where the twin's patch moves the same parameter the
   same way (or switches the same switch).

The result is a ``SimulatorCalibration``: ``overrides`` and ``switches`` for
``tipforce simulate`` (``--set``/``--effects``) and what the report says.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from physics.discrepancy.parameters import MIN_GAIN, PHYSICAL, ParameterFit, fit_parameters
from physics.trial import Trial

__all__ = ["SimulatorCalibration", "calibrate_simulator", "nominal_twin"]

TWIN_SEED = 7_000_000  # twin trials' seeds start here (a benchmark's are below 10⁶ per seed)
PUBLIC_META = ("surface", "tool", "sample_rate_hz", "ft_tare_seconds")
Say = Callable[[str], None]


@dataclass
class SimulatorCalibration:
    """What calibration found: parameters, effects and the simulator settings they give."""

    surface: str
    tool: str
    parameters: list[ParameterFit]
    effects: list[dict[str, Any]]  # named effects not explained by the twin (report form)
    patch_set: dict[str, float]  # patch values kept (``--set``)
    patch_effects: dict[str, bool]  # patch switches kept (``--effects``)
    twin_effects: list[str] = field(default_factory=list)
    dropped: list[dict[str, Any]] = field(default_factory=list)  # patch steps the twin shares
    replay_rmse: dict[str, float] = field(default_factory=dict)  # the diagnosis' held-out
    uncertain: list[dict[str, Any]] = field(default_factory=list)  # named, no patch step

    @property
    def overrides(self) -> dict[str, float]:
        """Return every calibrated value: the kept parameters, then the patch's."""
        return {**{p.name: p.calibrated for p in self.parameters if p.kept}, **self.patch_set}

    @property
    def switches(self) -> dict[str, bool]:
        return dict(self.patch_effects)

    @property
    def changed(self) -> bool:
        """Return whether the calibrated simulator differs from the nominal at all."""
        return bool(self.overrides or self.switches)

    def parameter_rows(self) -> list[dict[str, Any]]:
        """Return ``parameters`` as report.json lists them (name, nominal, calibrated)."""
        rows = [{"name": p.name, "nominal": p.nominal,
                 "calibrated": p.calibrated if p.kept else p.nominal, "kept": p.kept,
                 "gain": round(p.gain, 4), "outside_range": p.outside_range and p.kept,
                 "range": list(p.range), "source": "parameter fit"} for p in self.parameters]
        rows += [{"name": k, "nominal": None, "calibrated": v, "kept": True,
                  "source": "simulator patch"} for k, v in sorted(self.patch_set.items())]
        return rows


def nominal_twin(recs: Sequence[Trial], n: int, *, protocol: str = "paper", bench_seed: int = 0
                 ) -> list[Trial]:
    """Simulate n nominal trials of the recordings' regime, written as recordings are."""
    from physics.benchmark import load_protocol
    from physics.simulate import simulate_trial

    proto = load_protocol(protocol)
    first = recs[0]
    cols = list(first.frame.columns)
    out = []
    for i in range(n):
        sim = simulate_trial(first.surface, first.tool, seed=TWIN_SEED + i,
                             effects=proto.effects, plan_seed=proto.plan_seed(bench_seed),
                             tare_seconds=proto.tare_seconds)
        meta = {k: first.meta[k] for k in PUBLIC_META if k in first.meta}
        meta["trial_id"] = f"twin_{i:03d}"
        out.append(Trial(frame=sim.frame.loc[:, [c for c in cols if c in sim.frame.columns]],
                         meta=meta))
    return out


def _moves(value: float, nominal: float | None) -> int:
    if nominal is None or value == nominal:
        return 0
    return 1 if value > nominal else -1


def _patch_steps(patch: dict[str, Any]) -> tuple[dict[str, float], dict[str, bool]]:
    return ({str(k): float(v) for k, v in dict(patch.get("set", {})).items()},
            {str(k): bool(v) for k, v in dict(patch.get("effects", {})).items()})


def calibrate_simulator(recs: Sequence[Trial], *, protocol: str = "paper", bench_seed: int = 0,
                        twin: int = 5, holdout: float = 0.25, say: Say | None = None
                        ) -> SimulatorCalibration:
    """Calibrate the simulator to swab recordings of one regime (see the module's text)."""
    from physics.discrepancy.report import finding_entry
    from physics.discrepancy.swab import diagnose_swab
    from physics.params import load_regime
    from physics.trial import regime_name

    if not recs:
        raise ValueError("calibration needs at least one recording")
    regimes = {regime_name(r.surface, r.tool) for r in recs}
    if len(regimes) != 1:
        raise ValueError(f"calibration takes the recordings of one regime; got {sorted(regimes)}")
    tell = say or (lambda _msg: None)
    tell(f"simulating a nominal twin ({twin} trials, protocol {protocol})")
    twins = nominal_twin(recs, twin, protocol=protocol, bench_seed=bench_seed)
    tell("fitting the physical parameters on the twin (the nominal's own spread)")
    twin_fits = fit_parameters(twins, min_gain={n: 1.0 for n in PHYSICAL})
    need = {f.name: max(f.gain, 0.0) + MIN_GAIN for f in twin_fits}
    tell("fitting the physical parameters on the recordings")
    fits = fit_parameters(list(recs), min_gain=need, say=tell)
    kept = {f.name: f.calibrated for f in fits if f.kept}
    tell("diagnosing the twin and the recordings (missing effects, simulator patch)")
    paths = [_name(r, i) for i, r in enumerate(twins)]
    d_twin = diagnose_swab(paths, measured="fsr", holdout=holdout, effects=None, overrides={},
                           trials=twins)
    d = diagnose_swab([_name(r, i) for i, r in enumerate(recs)], measured="fsr",
                      holdout=holdout, effects=None, overrides=kept, trials=list(recs))
    twin_named = [f.effect for f in d_twin.findings if f.effect != "none"]
    fresh = [finding_entry(f) for f in d.findings
             if f.effect != "none" and f.effect not in twin_named]
    t_set, t_eff = _patch_steps(d_twin.patch or {})
    p_set, p_eff = _patch_steps(d.patch or {})
    regime = load_regime(recs[0].surface, recs[0].tool)
    keep_set: dict[str, float] = {}
    dropped: list[dict[str, Any]] = []
    for name, value in p_set.items():
        spec = regime.specs.get(name)
        nominal = spec.value if spec is not None else None
        if name in t_set and _moves(value, nominal) == _moves(t_set[name], nominal) != 0:
            dropped.append({"name": name, "value": value, "twin": t_set[name],
                            "why": "the twin's patch moves it the same way"})
        else:
            keep_set[name] = value
    keep_eff = {}
    for name, on in p_eff.items():
        if t_eff.get(name) == on:
            dropped.append({"name": name, "value": on, "twin": on,
                            "why": "the twin's patch switches it too"})
        else:
            keep_eff[name] = on
    effects = [e for e in fresh if _confirmed(str(e["effect"]), keep_set, keep_eff)]
    uncertain = [e for e in fresh if e not in effects]
    rmse = {k: float(v) for k, v in (d.patch or {}).items()
            if k in ("holdout_rmse_before", "holdout_rmse_after") and isinstance(v, int | float)}
    return SimulatorCalibration(surface=recs[0].surface, tool=recs[0].tool, parameters=fits,
                                effects=effects, patch_set=keep_set, patch_effects=keep_eff,
                                twin_effects=twin_named, dropped=dropped, replay_rmse=rmse,
                                uncertain=uncertain)


def _confirmed(effect: str, values: dict[str, float], switches: dict[str, bool]) -> bool:
    """Return whether a kept patch step is one of the simulator's forms of the effect."""
    from physics.discrepancy.swab_patch import SHAPE, SIMULATOR_SWITCHES, STRENGTH

    forms = SIMULATOR_SWITCHES.get(effect, ())
    params = {STRENGTH[f] for f in forms if f in STRENGTH} | {SHAPE[f] for f in forms
                                                              if f in SHAPE}
    return any(switches.get(f) for f in forms) or bool(params & set(values))


def _name(rec: Trial, i: int) -> Any:
    from pathlib import Path

    return Path(str(rec.meta.get("trial_id", f"trial{i}")))

