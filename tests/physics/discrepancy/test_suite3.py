"""Third suite (simulated, independent plants): play, a single ramp-and-hold, a current limit.

bench/diagnose_suite3.py runs every case and the real instrument recordings into
docs/results/discrepancy.md; here the cases that carry the issue's claims.
"""

from __future__ import annotations

import pytest

from physics.discrepancy.suite3 import Case3, default_cases3, run_case3

CASES = {c.name: c for c in default_cases3()}


def _pick(text: str) -> Case3:
    return next(c for name, c in CASES.items() if text in name)


@pytest.mark.parametrize("text", ["two-mass drive, play ±0.01", "cable, slack",
                                  "cable, bearing friction only"])
def test_play_is_named_backlash_with_its_width(text: str) -> None:
    o = run_case3(_pick(text))
    assert o.ranked[0] == "backlash", o.ranked
    assert abs(o.play_width - o.lost_motion) <= 0.3 * o.lost_motion, (o.play_width,
                                                                      o.lost_motion)
    assert o.after < 0.8 * o.before


@pytest.mark.parametrize("text", ["ramp-and-hold at the start, Prony",
                                  "ramp-and-hold logged from the hold on",
                                  "ramp-and-hold after a lead-in"])
def test_single_ramp_and_hold_is_never_drift_alone(text: str) -> None:
    o = run_case3(_pick(text))
    first = o.ranked[0]
    assert first == "viscoelastic_relaxation" or (
        first == "sensor_drift" and "viscoelastic_relaxation" in o.alternatives), o.ranked
    assert o.passed


@pytest.mark.parametrize("text", ["two-mass drive, no play", "cable, taut",
                                  "elastic, 2 Hz", "limit, measured motion"])
def test_null_cases_answer_none(text: str) -> None:
    assert run_case3(_pick(text)).ranked == ["none"]


def test_drift_and_current_limit_are_named() -> None:
    assert run_case3(_pick("elastic, sensor drift")).ranked[0] == "sensor_drift"
    assert run_case3(_pick("limit, planned motion")).ranked[0] == "saturation"
