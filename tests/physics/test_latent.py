"""Trial-to-trial latent causes (physics/latent.py): on, they correlate the parameters they
couple and keep every range and marginal; off, nothing is drawn and no trial changes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import kstest, spearmanr

from physics.benchmark import benchmark_jobs, load_protocol
from physics.latent import Latent, check_latents
from physics.params import ParameterError, RegimeParams, load_regime
from physics.sensors.fsr import FsrParams, conductance

LATENTS = {"latent_water": True, "session_wear": True, "grip_placement": True}
N = 1500


def _draws(params: RegimeParams, n: int = N) -> list[RegimeParams]:
    return [params.draw(np.random.default_rng(i)) for i in range(n)]


@pytest.fixture(scope="module")
def on() -> list[RegimeParams]:
    return _draws(load_regime("wood", "standard", effects=LATENTS))


@pytest.fixture(scope="module")
def off() -> list[RegimeParams]:
    return _draws(load_regime("wood", "standard"))


def test_the_latents_are_off_by_default_and_then_draw_nothing(off: list[RegimeParams]) -> None:
    base = load_regime("wood", "standard")
    bare = replace(base, latents={})  # as if the file had no [latent.*] tables
    for i, drawn in enumerate(off[:50]):
        assert drawn.latent_values == {}
        assert drawn.values() == bare.draw(np.random.default_rng(i)).values()
    assert {d["fsr.moisture"] for d in off} == {1.0}
    assert {d["tool.grip_offset"] for d in off} == {0.0}


@pytest.mark.parametrize(("latent", "key", "sign"), [
    ("water", "sponge.k1", -1), ("water", "fsr.moisture", 1), ("water", "sponge.relax_slow", 1),
    ("water", "sponge.squeeze_dose", 1), ("wear", "sponge.k1", -1),
    ("wear", "sponge.hysteresis", 1), ("wear", "fsr.creep", 1), ("grip", "tool.grip_offset", 1)])
def test_a_latent_moves_its_parameters_in_its_direction(on: list[RegimeParams], latent: str,
                                                        key: str, sign: int) -> None:
    rho = load_regime("wood", "standard").latents[latent].couplings[key]
    assert np.sign(rho) == sign
    r = spearmanr([d.latent_values[latent] for d in on], [d[key] for d in on])[0]
    # Spearman's ρ of a Gaussian copula with Pearson ρ: (6/π)·asin(ρ/2), within sampling noise.
    assert r == pytest.approx(6 / np.pi * np.arcsin(rho / 2), abs=0.06)


@pytest.mark.parametrize("key", ["sponge.k1", "sponge.relax_slow", "fsr.moisture", "fsr.creep",
                                 "tool.grip_offset"])
def test_every_coupled_parameter_keeps_its_range_and_a_uniform_marginal(
        on: list[RegimeParams], key: str) -> None:
    spec = load_regime("wood", "standard").specs[key]
    assert spec.lo is not None
    assert spec.hi is not None
    values = np.array([d[key] for d in on])
    assert values.min() >= spec.lo
    assert values.max() <= spec.hi
    assert kstest((values - spec.lo) / (spec.hi - spec.lo), "uniform").pvalue > 0.01


def test_parameters_no_latent_couples_are_drawn_as_before(on: list[RegimeParams],
                                                           off: list[RegimeParams]) -> None:
    coupled = {k for lat in load_regime("wood", "standard").latents.values()
               for k in lat.couplings}
    for a, b in zip(on[:50], off[:50], strict=True):
        assert {k: v for k, v in a.values().items() if k not in coupled} == \
            {k: v for k, v in b.values().items() if k not in coupled}
        assert any(a[k] != b[k] for k in coupled)


def test_a_parameter_fixed_with_set_is_not_moved() -> None:
    p = load_regime("wood", "standard", effects=LATENTS, overrides={"sponge.k1": 1234.0})
    assert {p.draw(np.random.default_rng(i))["sponge.k1"] for i in range(20)} == {1234.0}


def test_the_moisture_scales_the_fsr_reading() -> None:
    drawn = load_regime("wood", "standard", effects=LATENTS).draw(np.random.default_rng(3))
    wet = FsrParams.from_params(drawn)
    neutral = FsrParams.from_params(replace(drawn, specs={
        **drawn.specs, "fsr.moisture": replace(drawn.specs["fsr.moisture"], value=1.0)}))
    load = np.linspace(0.0, 4.0, 600)
    ratio = conductance(load, 1 / 300, wet)[1:] / conductance(load, 1 / 300, neutral)[1:]
    assert drawn["fsr.moisture"] != 1.0
    np.testing.assert_allclose(ratio, drawn["fsr.moisture"], rtol=1e-12)


@pytest.mark.parametrize(("latent", "error"), [
    (Latent("x", "nope", {"sponge.k1": 0.5}), "unknown effect 'nope'"),
    (Latent("x", "latent_water", {"sponge.k9": 0.5}), "unknown parameter 'sponge.k9'"),
    (Latent("x", "latent_water", {"contact.strain_ref": 0.5}), "has no range"),
    (Latent("x", "latent_water", {"sponge.k1": 0.8, "fsr.creep": 0.1}),
     "overfill sponge.k1 (Σρ² = 1.38)")])
def test_a_latent_that_cannot_be_used_is_refused(latent: Latent, error: str) -> None:
    base = load_regime("wood", "standard")
    with pytest.raises(ValueError, match=error.replace("(", r"\(").replace(")", r"\)")):
        check_latents({**base.latents, "x": latent}, base.specs, base.effects)


def test_a_correlation_beyond_one_is_refused() -> None:
    with pytest.raises(ValueError, match=r"correlation of 'sponge.k1' is 1.5, expected -1 … 1"):
        Latent.parse("x", {"effect": "latent_water", "couplings": {"sponge.k1": 1.5}})
    with pytest.raises(ValueError, match="expected a table with 'effect' and 'couplings'"):
        Latent.parse("x", {"couplings": {}})


def test_the_paper_latent_protocol_switches_them_on_and_the_user_can_switch_them_off() -> None:
    proto = load_protocol("paper-latent")
    wanted = {**LATENTS, "fsr_drying": True}
    assert proto.effects == wanted
    assert proto.record()["effects"] == wanted
    assert load_protocol("paper").effects == {}
    jobs = benchmark_jobs(protocol="paper-latent")
    assert all(j.effects == wanted for j in jobs)
    off = benchmark_jobs(protocol="paper-latent", effects={"latent_water": False})
    assert all(j.effects == {**wanted, "latent_water": False} for j in off)


def test_an_unknown_effect_in_a_protocol_is_still_refused_when_simulating() -> None:
    with pytest.raises(ParameterError, match="unknown effect 'latent_wter'"):
        load_regime("wood", "standard", effects={"latent_wter": True})


def test_a_wetter_sponge_reads_higher_on_the_fsr_per_newton_in_simulated_trials() -> None:
    # The trial-level signature of latent_water: the FSR's counts per newton of true tip
    # force follow the water the trial drew (through fsr.moisture), while with the latent
    # off the trials carry no latent at all.
    from physics.simulate import simulate_trial

    short = {"motion.duration": 6.0}
    water, per_newton = [], []
    for seed in range(10):
        trial = simulate_trial("wood", "standard", seed=seed, overrides=short,
                               effects={"latent_water": True})
        f = trial.frame[trial.frame["gt_fn"] > 1.0]
        water.append(trial.meta["latent"]["water"])
        per_newton.append(float(np.median(f["fsr"] / f["gt_fn"])))
    assert spearmanr(water, per_newton)[0] > 0.5
    assert "latent" not in simulate_trial("wood", "standard", seed=0, overrides=short).meta


def test_a_swab_further_out_in_the_gripper_presses_harder_on_the_same_path() -> None:
    # grip_placement's signature under the paper protocol's shared plan: the flange path is
    # the same in every trial, so the tip's extra length is extra depth and extra force.
    from physics.benchmark import load_protocol
    from physics.interfaces import PHASES
    from physics.simulate import simulate_trial

    plan_seed = load_protocol("paper").plan_seed(0)
    offset, force = [], []
    for seed in range(8):
        trial = simulate_trial("wood", "standard", seed=seed, plan_seed=plan_seed,
                               effects={"grip_placement": True}, tare_seconds=0.1)
        sliding = trial.frame["gt_phase"] == PHASES.index("sliding")
        offset.append(trial.meta["params"]["tool.grip_offset"])
        force.append(float(trial.frame.loc[sliding, "gt_fn"].median()))
    assert spearmanr(offset, force)[0] > 0.8
    assert max(force) - min(force) > 0.5  # N: ±1 mm of grip is about ±1 N here


def test_the_fsr_reads_less_as_the_trial_squeezes_the_sponge_and_only_then() -> None:
    # fsr_drying's signature: under a constant load the sensitivity falls with the load
    # the trial has put through the sponge so far (never back), by dry_loss at most;
    # with no load nothing is squeezed, and with the switch off the reading is untouched.
    from physics.sensors.fsr import drying

    p = load_regime("wood", "standard", effects={"fsr_drying": True})
    dt, dose, loss = 1 / 300, p["sponge.squeeze_dose"], p["fsr.dry_loss"]
    held = np.full(3000, 3.0)  # 10 s at 3 N
    f = drying(held, dt, p)
    assert np.all(np.diff(f) < 0)
    assert f[-1] == pytest.approx(1.0 - loss * (1.0 - np.exp(-30.0 / dose)), rel=1e-3)
    released = drying(np.concatenate([held, np.zeros(3000)]), dt, p)
    assert np.all(released[3000:] == released[2999])  # unloaded: it does not recover
    assert np.all(drying(np.zeros(100), dt, p) == 1.0)
    assert not load_regime("wood", "standard").enabled("fsr_drying")
