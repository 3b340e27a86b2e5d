"""The issue-13 failures, reproduced by the independent suite (simulated data), now pass.

Each case is built by ``physics/discrepancy/suite2.py`` (its own plants, integrated on a
fine grid; nothing shared with ``synthetic.py``). bench/diagnose_suite2.py runs the whole
suite and writes its pass rates per family into docs/results/discrepancy.md.
"""

from __future__ import annotations

import pytest

from physics.discrepancy.api import diagnose_recordings, frame_recording
from physics.discrepancy.diagnose import Diagnosis
from physics.discrepancy.effects import MAX_SENSOR_LAG_S
from physics.discrepancy.select import SelectConfig
from physics.discrepancy.suite2 import ISSUE_CASES, Case2, simulate2

PASSIVE = ("mass", "damper", "spring")


def _diagnose(case: Case2) -> Diagnosis:
    rec = simulate2(case)
    r = frame_recording(rec.frame, name=case.name, measured=rec.measured, motion=rec.motion)
    return diagnose_recordings([r], case.nominal, measured=rec.measured, motion=rec.motion)


def _physical(d: Diagnosis) -> None:
    """No negative passive term, no sensor lag beyond the bound, τ inside the record."""
    T = float(d.prob.t.max())
    for f in d.findings:
        for k, v in f.parameters.items():
            if k.removeprefix("nominal.") in PASSIVE:
                assert v * d.prob.orient >= -1e-9, (f.effect, k, v)
            if k in ("tau_s", "delay_s") and f.effect == "sensor_lag":
                assert v <= MAX_SENSOR_LAG_S, (k, v)
            if k.startswith("tau") and k.endswith("_s"):
                assert 0 < v <= 1.001 * T, (f.effect, k, v, T)


@pytest.mark.parametrize("key", list(ISSUE_CASES))
def test_issue_case_is_named_and_physical(key: str) -> None:
    case = ISSUE_CASES[key]
    d = _diagnose(case)
    ranked = [f.effect for f in d.findings]
    assert ranked[0] in case.truth, (key, ranked)
    assert d.holdout_after < 0.5 * d.holdout_before, (d.holdout_before, d.holdout_after)
    _physical(d)


def test_hardening_oscillator_trusts_the_prefilter_and_says_why() -> None:
    d = _diagnose(ISSUE_CASES["hardening oscillator"])
    assert d.derivatives["method"] == "prefilter", d.derivatives
    assert "biased" in str(d.derivatives["why"])
    params = d.findings[0].parameters
    assert 0.8 < params["nominal.mass"] < 1.2, params  # the simulated mass is 1 kg


def test_relaxation_evidence_says_what_separated_it_from_drift() -> None:
    d = _diagnose(ISSUE_CASES["polymer relaxation"])
    top = d.findings[0]
    assert top.effect == "viscoelastic_relaxation"
    assert "sensor_drift" in top.evidence
    assert "load change" in top.evidence


def test_look_alikes_within_the_margin_are_listed_with_the_experiment() -> None:
    # One ramp at the very start, then a hold: drift (a function of time) explains most of
    # it too (88 % against relaxation's 99.6 % with the default margin of 3 %). With a
    # margin of 50 % the drift is within it and must be offered as the alternative, with
    # its score and the experiment that separates the two.
    case = Case2("single ramp", "ramp_hold", "motion", "viscoelastic_relaxation", 1.0, 1200.0,
                 0.01, "lumped:spring,offset", 11, options={"lead": 0.0, "taumax": 0.3})
    rec = simulate2(case)
    r = frame_recording(rec.frame, name=case.name, measured=rec.measured, motion=rec.motion)
    d = diagnose_recordings([r], case.nominal, measured=rec.measured, motion=rec.motion,
                            config=SelectConfig(min_gain=0.5, max_effects=1))
    top = d.findings[0]
    assert top.effect == "viscoelastic_relaxation"
    alts = {str(a["effect"]): a for a in top.alternatives}
    assert "sensor_drift" in alts, top.alternatives
    drift = alts["sensor_drift"]
    assert float(drift["chosen_cv_gain"]) - float(drift["cv_gain"]) < 0.5
    assert "relaxation restarts at each step" in str(drift["experiment"])
    assert "load change" in str(drift.get("separated_by", "")), drift
    default = _diagnose(case)
    assert "sensor_drift" not in [a["effect"] for a in default.findings[0].alternatives]


@pytest.mark.parametrize("family", ["multisine", "ramp_hold", "sweep"])
def test_null_cases_answer_none(family: str) -> None:
    nominal = {"multisine": "lumped:mass,damper,spring,offset", "ramp_hold": "lumped:spring,offset",
               "sweep": "lumped:mass,damper,spring,offset"}[family]
    fs, T, drive = {"multisine": (100.0, 30.0, "force"), "ramp_hold": (2.0, 1200.0, "motion"),
                    "sweep": (500.0, 20.0, "motion")}[family]
    d = _diagnose(Case2(f"null {family}", family, drive, "none", fs, T, 0.01, nominal, 3))
    assert [f.effect for f in d.findings] == ["none"], [f.effect for f in d.findings]
