"""The gate's decision rule on given figures: the margin, its boundary, and what the reason says."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.adapt import AdaptationOutcome, Validation
from runtime.adapt.gate import _decide

# margin 25 %: keep = 0.75, so every threshold below is exact in binary floating point.
MARGIN = 0.25


def figures(z: float | None = 6.0, *, z0: float = 8.0, z_readout: float | None = 7.0,
            current: float | None = None, on_current: float | None = None,
            current_trials: int = 0, folds: int = 4) -> Validation:
    return Validation(z0=z0, current=current, z=z, z_readout=z_readout, folds=folds,
                      margin=MARGIN, current_trials=current_trials,
                      new_on_current_trials=on_current)


def test_a_fit_exactly_at_the_margin_is_accepted() -> None:
    decision, reason = _decide(figures(6.0), "z", 4, "N")
    assert decision == "accepted"
    assert "RMSE 6.00 N (z) vs z₀ 8.00 (needs ≤ 6.00)" in reason
    assert reason.endswith("; margin 25%")


def test_a_fit_just_short_of_the_margin_is_rejected() -> None:
    decision, reason = _decide(figures(float(np.nextafter(6.0, 7.0))), "z", 4, "N")
    assert decision == "rejected"
    assert "(needs ≤ 6.00)" in reason


def test_a_fit_better_than_z0_but_not_by_the_margin_is_rejected() -> None:
    assert _decide(figures(7.0), "z", 4, "N")[0] == "rejected"
    assert _decide(figures(3.0), "z", 4, "N")[0] == "accepted"


def test_the_chosen_mode_is_judged_not_the_other() -> None:
    val = figures(6.0, z_readout=7.5)
    assert _decide(val, "z", 4, "N")[0] == "accepted"
    decision, reason = _decide(val, "z+readout", 4, "N")
    assert decision == "rejected"
    assert "RMSE 7.50 N (z+readout)" in reason


def test_the_current_revision_exactly_at_the_margin_is_beaten() -> None:
    val = figures(2.0, current=8.0, on_current=6.0, current_trials=2)
    decision, reason = _decide(val, "z", 4, "N")
    assert decision == "accepted"
    assert reason == ("cross-validated RMSE 2.00 N (z) vs z₀ 8.00 (needs ≤ 6.00); "
                      "6.00 vs the current revision 8.00 on the 2 trial(s) it was not fitted "
                      "on (needs ≤ 6.00); margin 25%")


def test_the_current_revision_must_be_beaten_by_the_margin_too() -> None:
    short = figures(2.0, current=8.0, on_current=float(np.nextafter(6.0, 7.0)),
                    current_trials=2)
    assert _decide(short, "z", 4, "N")[0] == "rejected"
    # Beating the incumbent does not excuse failing z₀.
    val = figures(7.0, current=20.0, on_current=1.0, current_trials=2)
    assert _decide(val, "z", 4, "N")[0] == "rejected"


def test_the_incumbent_is_compared_on_its_own_trials_not_on_the_cv_figure() -> None:
    # The pooled CV RMSE would beat the incumbent; on the trials it was not fitted on, not.
    val = figures(2.0, current=4.0, on_current=3.5, current_trials=1)
    decision, reason = _decide(val, "z", 4, "N")
    assert decision == "rejected"
    assert "3.50 vs the current revision 4.00 on the 1 trial(s)" in reason
    assert "(needs ≤ 3.00)" in reason


def test_an_incumbent_fitted_on_every_trial_is_scored_on_these_trials() -> None:
    val = figures(2.0, current=8.0, on_current=6.0, current_trials=4, folds=4)
    decision, reason = _decide(val, "z", 4, "N")
    assert decision == "accepted"
    assert "6.00 vs the current revision 8.00 on these trials (needs ≤ 6.00); margin 25%" in reason


def test_without_a_current_figure_only_z0_is_compared() -> None:
    for val in (figures(2.0, current=1.0), figures(2.0, on_current=1.0)):
        decision, reason = _decide(val, "z", 4, "N")
        assert decision == "accepted"
        assert "current revision" not in reason


def test_one_trial_is_rejected_for_want_of_folds() -> None:
    decision, reason = _decide(figures(None, z_readout=None, folds=1), "z", 1, "N")
    assert decision == "rejected"
    assert "needs at least 2 support trials; got 1" in reason


def test_validation_reports_each_mode_and_every_figure() -> None:
    val = figures(6.0, z_readout=7.0, current=9.0, on_current=5.5, current_trials=3)
    assert val.of("z") == 6.0
    assert val.of("z+readout") == 7.0
    assert val.as_dict() == {"z0": 8.0, "current": 9.0, "z": 6.0, "z+readout": 7.0,
                             "folds": 4, "margin": MARGIN, "current_trials": 3,
                             "new_on_current_trials": 5.5}


@pytest.mark.parametrize(("readout", "stored"), [
    (((0.5, -1.0), 2.0), {"w": [0.5, -1.0], "b": 2.0}),
    (None, None),
])
def test_the_readout_is_stored_as_w_and_b(readout: tuple[tuple[float, ...], float] | None,
                                          stored: dict[str, object] | None) -> None:
    out = AdaptationOutcome(decision="accepted", reason="", requested="auto", mode="z",
                            validation=figures(), z=(0.0,), readout=readout, rmse_before=1.0,
                            rmse_after=1.0, n_rows=1, seconds=0.0)
    assert out.readout_dict() == stored
