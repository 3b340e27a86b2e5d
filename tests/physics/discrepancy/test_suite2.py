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


def test_single_ramp_lists_drift_as_alternative_when_within_margin() -> None:
    # A ramp at the very start and one hold: little separates relaxation from a drift that
    # starts with the file, so whichever wins, the other must be offered as an alternative
    # or be beaten by more than the margin.
    case = Case2("single ramp", "ramp_hold", "motion", "viscoelastic_relaxation", 1.0, 1200.0,
                 0.01, "lumped:spring,offset", 11, options={"lead": 0.0, "taumax": 0.3})
    d = _diagnose(case)
    top = d.findings[0]
    gains = d.scores[0]
    if "sensor_drift" in gains and gains[top.effect] - gains["sensor_drift"] < 0.03:
        alts = [a["effect"] for a in top.alternatives]
        assert "sensor_drift" in alts, (gains, alts)
        assert "hold" in str(top.alternatives[alts.index("sensor_drift")]["experiment"])


@pytest.mark.parametrize("family", ["multisine", "ramp_hold", "sweep"])
def test_null_cases_answer_none(family: str) -> None:
    nominal = {"multisine": "lumped:mass,damper,spring,offset", "ramp_hold": "lumped:spring,offset",
               "sweep": "lumped:mass,damper,spring,offset"}[family]
    fs, T, drive = {"multisine": (100.0, 30.0, "force"), "ramp_hold": (2.0, 1200.0, "motion"),
                    "sweep": (500.0, 20.0, "motion")}[family]
    d = _diagnose(Case2(f"null {family}", family, drive, "none", fs, T, 0.01, nominal, 3))
    assert [f.effect for f in d.findings] == ["none"], [f.effect for f in d.findings]
