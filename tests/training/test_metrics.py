"""Metrics: known values, newtons through the calibration (or the stated fallback)."""

from __future__ import annotations

import numpy as np
import pytest

from training.metrics import TrialPrediction, evaluate, mae, r2, rmse, to_newton, wilcoxon_p


def test_scores_on_known_values() -> None:
    y, p = np.array([0.0, 2.0, 4.0]), np.array([1.0, 2.0, 1.0])
    assert rmse(y, p) == pytest.approx(np.sqrt(10 / 3))
    assert mae(y, p) == pytest.approx(4 / 3)
    assert r2(y, p) == pytest.approx(1 - 10 / 8)
    assert np.isnan(r2(np.ones(3), p))


def test_newtons_use_the_trial_calibration_or_say_they_do_not() -> None:
    meta = {"calibration": {"coeffs": [0, 0, 0, 1e-6, 0.01, 0.1]}}
    n, src = to_newton(np.array([100.0]), meta)
    assert n[0] == pytest.approx(1e-6 * 1e4 + 1 + 0.1)
    assert src == "calibration polynomial"
    n, src = to_newton(np.array([240.0]), {})
    assert n[0] == pytest.approx(2.0)
    assert "120" in src


def test_evaluate_pools_and_reports_per_trial() -> None:
    preds = [TrialPrediction("a", np.arange(3), 3, np.array([0.0, 120, 240]),
                             np.array([0.0, 120, 360]), {}),
             TrialPrediction("b", np.arange(2), 2, np.array([60.0, 0]), np.array([60.0, 0]), {})]
    doc = evaluate(preds)
    assert doc["per_trial"][1]["rmse"] == 0.0
    assert doc["pooled"]["rmse"] == pytest.approx(np.sqrt(120**2 / 5))
    assert doc["pooled"]["rmse_n"] == pytest.approx(doc["pooled"]["rmse"] / 120)
    assert doc["newton_source"] == ["nominal 1 N = 120 ADC"]


def test_wilcoxon_detects_a_consistent_difference() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(20, 30, 14)
    assert wilcoxon_p(a, a + 5) < 0.01
    assert wilcoxon_p(a, a + rng.normal(0, 1, 14)) > 0.01
    assert np.isnan(wilcoxon_p(a, a))
