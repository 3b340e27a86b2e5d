"""The greedy selection on stand-in effects: which candidates are scored, taken and reported."""

from __future__ import annotations

import numpy as np
import pytest

from physics.discrepancy.fitting import fit_design
from physics.discrepancy.problem import Problem
from physics.discrepancy.select import REFIT, SelectConfig, Selection, Step, assemble, select
from tests.physics.discrepancy.select_support import N, noise, only, problem, stub

FAST = SelectConfig(n_boot=60)


def _data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = problem()
    friction, cubic = np.sign(p.v), p.x**3
    y = 2.0 * p.x + 0.5 + 0.3 * friction + 0.1 * cubic + noise()
    return y, friction, cubic


def test_the_strongest_effect_enters_first_and_the_next_is_scored_against_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, cubic = _data()
    a, b = stub("alpha", friction), stub("beta", cubic)
    only(monkeypatch, a, b)
    p = problem(y)
    sel = select(p, SelectConfig(n_boot=60, max_effects=2))
    assert [s.effect for s in sel.steps] == ["alpha", "beta"]
    first, second = sel.steps
    assert first.runner_up == "beta"
    assert first.runner_fit is not None
    runner_gain = 1.0 - first.runner_fit.cv_total / sel.nominal.cv_total
    assert runner_gain == pytest.approx(sel.scores[0]["beta"])
    assert second.runner_up == ""
    assert second.runner_fit is None
    # Each step's gain is the cut of the model it joins, not of the nominal one.
    assert first.gain == pytest.approx(1.0 - first.fit.cv_total / sel.nominal.cv_total)
    assert second.gain == pytest.approx(1.0 - second.fit.cv_total / first.fit.cv_total)
    assert sel.scores[0] == {"alpha": first.gain, "beta": pytest.approx(sel.scores[0]["beta"])}
    assert list(sel.scores[1]) == ["beta"]
    assert sel.final is second.fit
    assert [v.effect for v in sel.chosen] == ["alpha", "beta"]
    assert sel.prob is p
    assert sel.refit is False
    assert len(sel.decided) == len(sel.free_runs) == 2
    # The second step's bank saw the prediction of the model with the first effect.
    np.testing.assert_array_equal(b.seen[1].prediction, first.fit.prediction)
    np.testing.assert_array_equal(b.seen[0].prediction, sel.nominal.prediction)
    assert a.calls == 1  # never offered again once taken
    # Banks, preconditions and checks see this problem in its orientation.
    assert all(c.prob is p and c.orient == 1.0 for c in a.seen + b.seen)
    asked = [c if isinstance(c, Problem) else c.prob for c in a.asked + b.asked]
    assert len(asked) >= 5
    assert all(q is p for q in asked)


def test_max_effects_caps_the_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, cubic = _data()
    only(monkeypatch, stub("alpha", friction), stub("beta", cubic))
    sel = select(problem(y), SelectConfig(n_boot=60, max_effects=1))
    assert [s.effect for s in sel.steps] == ["alpha"]
    assert len(sel.scores) == 1


def test_without_a_config_the_defaults_are_used(monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, _ = _data()
    only(monkeypatch, stub("alpha", friction), stub("beta", np.cos(np.arange(N))))
    plain = select(problem(y))
    named = select(problem(y), SelectConfig())
    assert [s.effect for s in plain.steps] == [s.effect for s in named.steps] == ["alpha"]
    assert plain.steps[0].confidence == named.steps[0].confidence
    assert plain.scores == named.scores


def test_nothing_is_taken_when_no_candidate_cuts_the_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    only(monkeypatch, stub("alpha", np.cos(np.arange(N) * 1.3)),
         stub("beta", np.sin(np.arange(N) * 0.7)))
    sel = select(problem(2.0 * p.x + noise()), FAST)
    assert sel.steps == []
    assert sel.final is sel.nominal
    assert sel.chosen == []
    assert len(sel.scores) == 1
    assert set(sel.scores[0]) == {"alpha", "beta"}


def test_the_nominal_fit_is_the_plain_nominal_model_even_with_refit_terms(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem(refit={"spring": 1.5}, free=("offset",))
    p.y = 2.0 * p.x + 0.5 + noise()
    only(monkeypatch, stub("alpha", np.cos(np.arange(N) * 1.3)))
    sel = select(p, FAST)
    assert sel.nominal.design.labels == ["offset"]
    ref = fit_design(p, assemble(p, [], refit=False))
    assert sel.nominal.cv_total == pytest.approx(ref.cv_total)


def test_inadmissible_and_implausible_banks_are_not_scored(
        monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, cubic = _data()
    only(monkeypatch, stub("alpha", friction, admits=False),
         stub("beta", friction, implausible=(0,)), stub("gamma", cubic))
    sel = select(problem(y), FAST)
    assert set(sel.scores[0]) == {"gamma"}


def test_an_implausible_variant_is_skipped_and_the_next_one_still_scored(
        monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, _cubic = _data()
    p = problem(y)
    only(monkeypatch, stub("alpha", friction, np.tanh(20.0 * p.v), implausible=(0,)))
    sel = select(p, SelectConfig(n_boot=60, max_effects=1))
    assert sel.steps[0].variant is not None
    assert sel.steps[0].variant.params == {"i": 1}


def test_of_equally_good_variants_the_first_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, cubic = _data()
    only(monkeypatch, stub("alpha", cubic, friction, friction.copy()), stub("beta", cubic))
    sel = select(problem(y), SelectConfig(n_boot=60, max_effects=1))
    assert sel.steps[0].variant is not None
    assert sel.steps[0].variant.params == {"i": 1}


def test_a_static_bank_is_built_once_and_a_moving_one_every_step(
        monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, cubic = _data()
    weak = np.cos(np.arange(N) * 1.3)
    a, s, m = stub("alpha", friction), stub("still", weak, static=True), stub("moved", weak)
    only(monkeypatch, a, s, m, stub("beta", cubic))
    sel = select(problem(y), SelectConfig(n_boot=60, max_effects=3))
    assert [st.effect for st in sel.steps] == ["alpha", "beta"]
    assert len(sel.scores) == 3
    assert (s.calls, m.calls) == (1, 3)
    assert "still" in sel.scores[2]
    assert "moved" in sel.scores[2]


def test_motion_effects_are_left_out_on_a_record_that_barely_moves(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def ramp_then_hold(ramp: int) -> list[str]:
        p = problem()
        x = np.zeros(N)
        x[100:100 + ramp] = np.linspace(0.0, 1.0, ramp)
        x[100 + ramp:] = 1.0
        v = np.zeros(N)
        v[100:100 + ramp] = 1.0
        p.x, p.v, p.free.matrix[:, 0] = x, v, x
        p.y = 2.0 * x + 0.5 + 0.3 * np.cos(np.arange(N)) + noise()
        only(monkeypatch, stub("mover", np.cos(np.arange(N)), needs_motion=True),
             stub("other", np.cos(np.arange(N) * 0.3)))
        return list(select(p, SelectConfig(n_boot=60, max_effects=1)).scores[0])

    # MIN_MOVING: 5 % of the samples taken while the motion moves.
    assert ramp_then_hold(60) == ["mover", "other"]
    assert ramp_then_hold(59) == ["other"]


def test_the_refit_candidate_is_offered_until_refits_are_on(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem(refit={"spring": 1.5}, free=("offset",))
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) + 0.1 * p.x**3 + noise()
    only(monkeypatch, stub("alpha", np.sign(p.v)), stub("beta", p.x**3))
    sel = select(p, SelectConfig(n_boot=60, max_effects=2))
    assert REFIT in sel.scores[0]
    assert [s.effect for s in sel.steps] == ["alpha", "beta"]
    # With refit terms, the first accepted step switches the refits on for good.
    assert REFIT not in sel.scores[1]
    assert sel.refit is True
    assert "refit:spring" in sel.steps[0].fit.design.labels


def test_a_wrong_nominal_value_is_named_a_parameter_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem(refit={"spring": 1.5}, free=("offset",))
    p.y = 2.0 * p.x + 0.5 + noise()
    # alpha explains the error only as well as refitting the spring does: refit wins.
    only(monkeypatch, stub("alpha", p.x + 1e-3 * np.cos(np.arange(N))))
    sel = select(p, SelectConfig(n_boot=60, max_effects=1))
    step = sel.steps[0]
    assert step.effect == REFIT
    assert step.variant is None
    assert sel.refit is True
    assert sel.chosen == []
    assert step.fit.coef()["refit:spring"] == pytest.approx(0.5, abs=0.01)


def test_the_default_fields_of_a_step_and_a_selection() -> None:
    p = problem(2.0 * problem().x)
    fit = fit_design(p, assemble(p, [], refit=False))
    step = Step(effect="alpha", variant=None, fit=fit, gain=0.5, confidence=0.9)
    assert (step.runner_up, step.alternatives, step.runner_fit) == ("", [], None)
    assert (step.decided_by, step.anchor, step.unseparated) == ("equation error", "", [])
    sel = Selection(nominal=fit, steps=[])
    assert (sel.scores, sel.refit, sel.prob, sel.free_runs, sel.decided) == ([], False, None,
                                                                             [], [])
    assert SelectConfig() == SelectConfig(min_gain=0.03, min_support=0.9, max_effects=3,
                                          n_boot=400, seed=0)
    assert REFIT == "parameter_error"


def test_the_lowest_cross_validated_error_wins_whatever_the_name(
        monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, cubic = _data()
    only(monkeypatch, stub("alpha", cubic), stub("zeta", friction))
    sel = select(problem(y), SelectConfig(n_boot=60, max_effects=1))
    assert [s.effect for s in sel.steps] == ["zeta"]
    assert sel.steps[0].runner_up == "alpha"


def test_an_effect_confined_to_late_samples_is_chosen_with_its_gate(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    late = (p.t > 0.5 * p.t[-1]).astype(float)
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) * late + noise()
    only(monkeypatch, stub("alpha", np.sign(p.v), gateable=True), stub("beta", p.x**3))
    step = select(p, SelectConfig(n_boot=60, max_effects=1)).steps[0]
    assert step.variant is not None
    assert (step.effect, step.variant.gate, step.variant.names) == ("alpha", "late",
                                                                    ["w0|late"])


def test_a_transform_effect_is_fitted_with_the_refit_terms_on(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem(refit={"spring": 1.5}, free=("offset",))
    p.y = 2.0 * np.roll(p.x, 8) + 0.5 + noise()
    only(monkeypatch, stub("alpha", p.x, transform=lambda s: np.roll(s, 8, axis=0)),
         stub("beta", np.cos(np.arange(N) * 1.3)))
    sel = select(p, SelectConfig(n_boot=60, max_effects=1))
    assert sel.steps[0].effect == "alpha"
    assert sel.steps[0].fit.design.labels == ["offset", "refit:spring"]


def test_the_selection_stops_when_no_effect_is_left_to_score(
        monkeypatch: pytest.MonkeyPatch) -> None:
    y, friction, cubic = _data()
    only(monkeypatch, stub("alpha", friction), stub("beta", cubic))
    sel = select(problem(y), SelectConfig(n_boot=60, max_effects=3))
    assert [s.effect for s in sel.steps] == ["alpha", "beta"]
    assert len(sel.scores) == len(sel.decided) == len(sel.free_runs) == 2
    only(monkeypatch, stub("alpha", friction, admits=False))
    sel = select(problem(y), SelectConfig(n_boot=60))
    assert sel.steps == []
    assert sel.scores == []
