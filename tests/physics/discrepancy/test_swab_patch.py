"""Every effect the swab diagnosis can name has a simulator patch that changes the replay.

For each effect: swab trials simulated directly (short ones, to keep CI fast), the effect
added to the recorded FSR channel afterwards (``swab_after.py``), and the patch search
given that effect's name: the patched replay must come closer to the recording on the
held-out blocks. bench/diagnose_swab_after.py runs the full-length trials through the whole
diagnosis (≥ 33 % closer is the target there).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from physics.discrepancy.effects import VOCABULARY
from physics.discrepancy.swab import SIMULATOR_SWITCHES, swab_problem
from physics.discrepancy.swab_after import AFTER_CASES, PATCH_CLOSER, AfterCase, after_trials
from physics.discrepancy.swab_patch import simulator_patch

SHORT_S = 6.0
ONE_PER_EFFECT = list({c.truth: c for c in reversed(AFTER_CASES)}.values())
#: The loops of the sponge's force, which need the foam-pad switches (sponge_loss,
#: sponge_yield): the chain's own sponge_hysteresis brought them 15-23 % closer.
FOAM_LOOPS = [c for c in AFTER_CASES if "in the sponge" in c.name]
FOAM_SWITCHES = {"sponge_loss", "sponge_yield"}


def test_every_nameable_effect_has_a_case_and_switches() -> None:
    named = {c.truth for c in AFTER_CASES}
    assert named == set(VOCABULARY) - {"none"}
    assert set(SIMULATOR_SWITCHES) == named - {"parameter_error"}  # that one is --set


@pytest.mark.parametrize("case", ONE_PER_EFFECT, ids=[c.truth for c in ONE_PER_EFFECT])
def test_patch_brings_the_replay_closer(case: AfterCase) -> None:
    trials = after_trials(case, duration=SHORT_S)
    prob, _ = swab_problem([Path(f"s{s}") for s in case.seeds], measured="fsr", holdout=0.25,
                           effects=None, overrides={}, trials=trials)
    patch = simulator_patch(trials, prob, [case.truth], effects=None, overrides={})
    before, after = float(patch["holdout_rmse_before"]), float(patch["holdout_rmse_after"])
    assert patch["effects"] or patch["set"], patch["tried"]
    assert after < 0.85 * before, (case.name, before, after, patch["set"])


@pytest.mark.parametrize("case", FOAM_LOOPS, ids=["loss_factor", "jenkins"])
def test_sponge_force_loops_are_patched_by_a_foam_switch(case: AfterCase) -> None:
    trials = after_trials(case, duration=SHORT_S)
    prob, _ = swab_problem([Path(f"s{s}") for s in case.seeds], measured="fsr", holdout=0.25,
                           effects=None, overrides={}, trials=trials)
    patch = simulator_patch(trials, prob, ["hysteresis"], effects=None, overrides={})
    before, after = float(patch["holdout_rmse_before"]), float(patch["holdout_rmse_after"])
    switched = patch["effects"]
    assert isinstance(switched, dict)
    assert FOAM_SWITCHES & set(switched), patch["tried"]
    assert after < (1.0 - PATCH_CLOSER) * before, (case.name, before, after, patch["set"])


@pytest.mark.parametrize(("effects", "values"), [
    ("+fsr_turn_on", {"fsr.hysteresis": 0.09, "fsr.turn_on": 0.2}),
    ("+sponge_loss,+sponge_yield", {"fsr.loss_factor": 0.1, "fsr.yield_force": 0.2}),
], ids=["seat", "foam_loops"])
def test_fsr_stage_replay_equals_the_full_replay(effects: str, values: dict[str, float]) -> None:
    from physics.discrepancy.swab_replay import Predictor, nominal_effects, replay

    trials = after_trials(AFTER_CASES[0], duration=SHORT_S)[:1]
    fast = Predictor(trials, "fsr")(effects, values)
    full = replay(trials[0], effects=nominal_effects(effects), overrides=values)
    assert np.array_equal(fast, full.frame["fsr"].to_numpy())
    plain = replay(trials[0], effects=nominal_effects(None), overrides={})
    assert not np.array_equal(fast, plain.frame["fsr"].to_numpy())  # the switches act
