"""Each finding of a diagnosis: its compact model, parameters, evidence and look-alikes."""

from __future__ import annotations

import numpy as np
import pytest

from physics.discrepancy.diagnose import Diagnosis, diagnose_problem
from physics.discrepancy.library import experiment
from physics.discrepancy.select import SelectConfig
from tests.physics.discrepancy.select_support import (
    N,
    Refit,
    memory_look_alikes,
    noise,
    only,
    patchy,
    problem,
    stub,
)

ONE = SelectConfig(n_boot=60, max_effects=1)
TWO = SelectConfig(n_boot=60, max_effects=2)


def test_each_finding_reports_its_compact_model_after_the_ones_before(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) + 0.1 * p.x**3 + noise()
    a, b = stub("alpha", np.sign(p.v), says="alpha seen"), stub("beta", p.x**3)
    only(monkeypatch, a, b)
    d = diagnose_problem(p, TWO)
    first, second = d.findings
    steps = d.selection.steps
    assert (first.effect, first.model) == ("alpha", "alpha model 0")
    assert first.evidence == ("alpha seen; it cuts the cross-validated squared error by "
                              f"{100 * steps[0].gain:.0f} % (next best: beta)")
    assert second.evidence == (f"it cuts the cross-validated squared error by "
                               f"{100 * steps[1].gain:.0f} %")
    w = d.final.coef()
    assert second.weights == w
    assert set(w) == {"spring", "offset", "alpha:w0", "beta:w0"}  # the first stays in
    assert first.parameters == {"i": 0.0, "w0": float(f"{first.weights['alpha:w0']:.6g}"),
                                "nominal.spring": float(f"{first.weights['spring']:.6g}"),
                                "nominal.offset": float(f"{first.weights['offset']:.6g}")}
    assert first.parameters["w0"] != first.weights["alpha:w0"]  # six significant digits
    assert first.recipe == {"form": "alpha model 0", "p": 0.0, "gate": "", "gate_value": 0.0}
    assert first.confidence == round(steps[0].confidence, 3)
    assert first.decided_by == steps[0].decided_by == "equation error and free run"
    assert first.alternatives == []
    # The compact forms were fitted on the nominal model's prediction, then on alpha's.
    np.testing.assert_array_equal(a.refined[0].prediction, d.selection.nominal.prediction)
    np.testing.assert_allclose(b.refined[0].prediction, first_fit_prediction(d), rtol=1e-12)
    assert a.refined[0].orient == 1.0


def first_fit_prediction(d: Diagnosis) -> np.ndarray:
    """Return the prediction of the model with the first compact form (weights of finding 1)."""
    p, w = d.prob, d.findings[0].weights
    return np.asarray(w["spring"] * p.x + w["offset"] + w["alpha:w0"] * np.sign(p.v))


def test_the_orientation_given_to_the_forms_is_the_measured_signals(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = -(2.0 * p.x + 0.5 + 0.3 * np.sign(p.v)) + noise()
    a = stub("alpha", -np.sign(p.v))
    only(monkeypatch, a, stub("beta", p.x**3))
    d = diagnose_problem(p, ONE)
    assert d.findings[0].effect == "alpha"
    assert a.refined[0].orient == -1.0


def test_a_refit_finding_gives_the_corrected_and_the_nominal_values(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem(refit={"spring": 1.5, "damper": 0.2}, free=("offset",))
    p.y = 2.0 * p.x + 0.2 * p.v + 0.5 + noise()
    only(monkeypatch, Refit(), stub("alpha", np.cos(np.arange(N) * 1.3)))
    d = diagnose_problem(p, ONE)
    f = d.findings[0]
    assert (f.effect, f.model) == ("parameter_error", "refit of spring, damper")
    coef = d.selection.steps[0].fit.coef()
    assert f.parameters == {"spring": float(f"{1.5 + coef['refit:spring']:.6g}"),
                            "spring_nominal": 1.5,
                            "damper": float(f"{0.2 + coef['refit:damper']:.6g}"),
                            "damper_nominal": 0.2}
    assert f.parameters["spring"] == pytest.approx(2.0, abs=0.01)
    assert f.recipe == {}
    assert f.weights == coef
    assert d.final is d.selection.steps[0].fit


def test_an_effect_without_a_compact_form_is_left_out(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) + 0.1 * p.x**3 + noise()
    only(monkeypatch, stub("alpha", np.sign(p.v), formless=True), stub("beta", p.x**3))
    d = diagnose_problem(p, TWO)
    assert [s.effect for s in d.selection.steps] == ["alpha", "beta"]
    assert [f.effect for f in d.findings] == ["beta"]
    assert set(d.findings[0].weights) == {"spring", "offset", "beta:w0"}


def test_no_finding_says_the_best_candidate_and_its_cut(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) + noise()
    only(monkeypatch, stub("alpha", np.sign(p.v)), stub("beta", np.cos(np.arange(N) * 1.3)))
    d = diagnose_problem(p, SelectConfig(n_boot=60, max_effects=1, min_gain=1.5))
    (f,) = d.findings
    best = d.scores[0]["alpha"]
    assert best > d.scores[0]["beta"]
    assert (f.effect, f.model, f.parameters) == ("none", "nominal", {})
    assert f.evidence == ("no candidate cuts the cross-validated squared error by 150 % or "
                          f"more (best: alpha, {100 * best:.1f} %)")
    assert f.confidence == round(1.0 - best, 3)
    assert d.final is d.selection.nominal
    assert d.holdout_after == d.holdout_before


def test_a_candidate_that_makes_things_worse_leaves_full_confidence_in_none(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = 2.0 * p.x + 0.5 + noise()
    only(monkeypatch, stub("alpha", np.cos(np.arange(N) * 1.3)))
    d = diagnose_problem(p, ONE)
    assert d.scores[0]["alpha"] < 0.0
    assert d.findings[0].confidence == 1.0
    assert "(best: alpha, -" in d.findings[0].evidence
    assert "by 3 % or more" in d.findings[0].evidence


def test_with_no_step_scored_none_has_no_best(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = 2.0 * p.x + noise()
    only(monkeypatch, stub("alpha", np.sign(p.v)))
    d = diagnose_problem(p, SelectConfig(max_effects=0))
    assert d.findings[0].evidence.endswith("(best: , 0.0 %)")
    assert d.findings[0].confidence == 1.0


def test_memory_look_alikes_are_reported_with_what_separated_them(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = memory_look_alikes(monkeypatch)
    d = diagnose_problem(p, ONE)
    f = d.findings[0]
    step = d.selection.steps[0]
    assert "; alpha beats beta by its fit" in f.evidence
    assert f.evidence.endswith(f"; load events: {step.anchor}")
    ((name, gain, _),) = step.alternatives
    (alt,) = f.alternatives
    assert alt["effect"] == name == "beta"
    assert alt["cv_gain"] == round(gain, 4)
    assert alt["chosen_cv_gain"] == round(step.gain, 4)
    assert alt["experiment"] == experiment("alpha", "beta") == "alpha sign versus beta sign"
    assert str(alt["separated_by"]).startswith("alpha beats beta by its fit")
    assert alt["not_separated"] == step.anchor
    assert set(alt) == {"effect", "cv_gain", "chosen_cv_gain", "experiment", "separated_by",
                        "not_separated"}
    assert d.alternatives == [{"instead_of": "alpha", **alt}]


def test_a_plain_look_alike_gets_no_separating_fact(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    f, g = np.sign(p.v), np.tanh(3.0 * p.v)
    p.y = 2.0 * p.x + 0.5 + 0.3 * f + noise()
    only(monkeypatch, stub("alpha", f), stub("beta", g))
    d = diagnose_problem(p, SelectConfig(n_boot=60, max_effects=1, min_gain=0.5))
    (alt,) = d.findings[0].alternatives
    assert set(alt) == {"effect", "cv_gain", "chosen_cv_gain", "experiment"}
    assert d.findings[0].evidence.endswith("(next best: beta)")


def test_a_speed_fact_is_added_unless_the_evidence_already_says_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    f, g = np.sign(p.v), np.tanh(3.0 * p.v)
    p.y = 2.0 * p.x + 0.5 + 0.3 * f + noise()
    only(monkeypatch, stub("alpha", f, rate="independent"), stub("beta", g, rate="dependent"))
    told = diagnose_problem(p, ONE).findings[0].evidence
    assert "(next best: beta); the loop's half-width is " in told
    assert told.endswith("it does not grow with speed, as alpha and unlike beta")
    only(monkeypatch, stub("alpha", f, rate="independent", says="the loop's half-width is flat"),
         stub("beta", g, rate="dependent"))
    said = diagnose_problem(p, ONE).findings[0].evidence
    assert said == ("the loop's half-width is flat; it cuts the cross-validated squared error "
                    f"by {told.split('by ')[1].split(' %')[0]} % (next best: beta)")


def test_a_gated_effect_is_refined_under_its_gate(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    late = (p.t > 0.5 * p.t[-1]).astype(float)
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) * late + noise()
    only(monkeypatch, stub("alpha", np.sign(p.v), gateable=True), stub("beta", p.x**3))
    d = diagnose_problem(p, ONE)
    assert d.selection.steps[0].variant is not None
    assert d.selection.steps[0].variant.gate == "late"
    f = d.findings[0]
    assert f.model.startswith("alpha model 0, only late (t >= ")
    assert f.recipe["gate"] == "active_from_fraction_of_T"


def test_the_forms_are_fitted_on_the_problem_the_steps_used(
        monkeypatch: pytest.MonkeyPatch) -> None:
    lag_col = np.cos(np.arange(N) * 0.05)
    p, alt = problem(), problem()
    p.free.matrix[:, 0] = np.roll(p.x, 8)
    p.y = 2.0 * alt.x + 0.5 + 0.3 * lag_col + noise()
    alt.y = p.y.copy()
    p.alt = alt
    lag = stub("lag", lag_col, lag_window=True)
    only(monkeypatch, lag, stub("other", np.cos(np.arange(N) * 1.7)))
    d = diagnose_problem(p, ONE)
    assert d.selection.prob is alt
    assert lag.refined[0].prob is alt
    # The report stays on the problem given: its held-out blocks and its measured signal.
    assert d.prob is p
    h = p.holdout_mask
    assert d.holdout_after == pytest.approx(float(np.sqrt(np.mean(
        (p.y - d.final.prediction)[h] ** 2))))


def test_the_evidence_is_read_off_the_nominal_residual(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) + noise()
    a = stub("alpha", np.sign(p.v), says="alpha seen")
    only(monkeypatch, a, stub("beta", p.x**3))
    d = diagnose_problem(p, ONE)
    ((prob, r0, yhat0, params),) = a.told
    assert prob is p
    np.testing.assert_array_equal(yhat0, d.selection.nominal.prediction)
    np.testing.assert_array_equal(r0, p.y - d.selection.nominal.prediction)
    assert params["w0"] == pytest.approx(d.findings[0].parameters["w0"], rel=1e-5)


def test_a_found_term_is_modelled_with_the_refit_terms(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem(refit={"spring": 1.5}, free=("offset",))
    p.y = 2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) + noise()
    only(monkeypatch, Refit(), stub("alpha", np.sign(p.v)))
    d = diagnose_problem(p, ONE)
    f = d.findings[0]
    assert f.effect == "alpha"
    assert set(f.weights) == {"offset", "refit:spring", "alpha:w0"}
    assert f.parameters["nominal.spring"] == pytest.approx(2.0, abs=0.01)


def test_the_confidence_is_given_to_three_decimals(monkeypatch: pytest.MonkeyPatch) -> None:
    p, alpha = patchy()
    only(monkeypatch, alpha)
    d = diagnose_problem(p, SelectConfig(n_boot=300, max_effects=1, min_gain=0.2,
                                         min_support=0.0))
    raw = d.selection.steps[0].confidence
    assert round(raw, 3) != round(raw, 4)  # a share of 300 resamples
    assert d.findings[0].confidence == round(raw, 3)


def test_only_the_unseparated_look_alike_is_marked_so(monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    decay = np.exp(-p.t / 2.0)
    p.y = 2.0 * p.x + 0.5 + 0.3 * decay + noise()
    only(monkeypatch, stub("alpha", decay, memory="event"),
         stub("beta", decay + 0.05 * p.t / p.t[-1], memory="time"),
         stub("gamma", decay + 0.02 * np.cos(np.arange(N) * 1.3)))
    d = diagnose_problem(p, ONE)
    marked = {str(a["effect"]): "not_separated" in a for a in d.findings[0].alternatives}
    assert marked == {"beta": True, "gamma": False}
