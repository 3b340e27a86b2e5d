"""The diagnosis report: held-out RMSE and whiteness on exactly the held-out blocks."""

from __future__ import annotations

import numpy as np
import pytest

from physics.discrepancy.diagnose import Diagnosis, _rmse, diagnose_problem
from physics.discrepancy.locate import channel_rmse, segments
from physics.discrepancy.problem import Problem
from physics.discrepancy.select import SelectConfig
from physics.discrepancy.whiteness import whiteness
from tests.physics.discrepancy.select_support import noise, only, problem, stub

CFG = SelectConfig(n_boot=60, max_effects=2)


def _loud_holdout() -> Problem:
    """Return two effects to find, with noise twenty times larger in the held-out blocks."""
    p = problem()
    h = p.holdout_mask
    p.y = (2.0 * p.x + 0.5 + 0.3 * np.sign(p.v) + 0.1 * p.x**3 + noise()
           + np.where(h, noise(scale=0.2, seed=3), 0.0))
    return p


def _diagnosed(monkeypatch: pytest.MonkeyPatch, p: Problem, cfg: SelectConfig = CFG,
               **kw: object) -> Diagnosis:
    only(monkeypatch, stub("alpha", np.sign(p.v), says="alpha seen"), stub("beta", p.x**3),
         stub("gamma", np.cos(np.arange(p.n) * 1.3)))
    return diagnose_problem(p, cfg, **kw)  # type: ignore[arg-type]


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r**2)))


def test_the_after_fix_rmse_is_the_held_out_blocks_one(monkeypatch: pytest.MonkeyPatch) -> None:
    p = _loud_holdout()
    d = _diagnosed(monkeypatch, p)
    assert [f.effect for f in d.findings] == ["alpha", "beta"]
    h = p.holdout_mask
    r1 = p.y - d.final.prediction
    held, everywhere, trained = _rms(r1[h]), _rms(r1), _rms(r1[~h])
    assert trained < 0.5 * everywhere < 0.5 * held  # the three differ: only one is reported
    assert d.holdout_after == pytest.approx(held, rel=1e-12)
    r0 = p.y - d.selection.nominal.prediction
    assert d.holdout_before == pytest.approx(_rms(r0[h]), rel=1e-12)
    assert d.holdout_before != pytest.approx(_rms(r0), rel=1e-3)


def test_the_held_out_blocks_are_the_problems_own(monkeypatch: pytest.MonkeyPatch) -> None:
    p = _loud_holdout()
    d = _diagnosed(monkeypatch, p)
    assert d.prob is p
    np.testing.assert_array_equal(np.unique(p.block[p.holdout_mask]), p.holdout_blocks)
    assert len(p.holdout_blocks) == 3


def test_the_whiteness_is_read_on_the_held_out_residuals(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = _loud_holdout()
    d = _diagnosed(monkeypatch, p)
    h = p.holdout_mask
    assert d.whiteness_before == whiteness((p.y - d.selection.nominal.prediction)[h]).to_dict()
    assert d.whiteness_after == whiteness((p.y - d.final.prediction)[h]).to_dict()
    assert d.whiteness_after != whiteness(p.y - d.final.prediction).to_dict()


def test_the_report_carries_the_selection_and_the_channel_errors(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = _loud_holdout()
    p.derivatives = {"method": "savgol", "window_samples": 11}
    extra = [{"name": "fsr", "rmse": 0.5}]
    d = _diagnosed(monkeypatch, p, extra_channels=extra)
    r0 = p.y - d.selection.nominal.prediction
    assert d.channels == [{"name": "y", "rmse": round(channel_rmse(p, r0), 6)}, *extra]
    assert d.segments == segments(p, r0, d.selection.nominal.prediction)
    assert d.scores is d.selection.scores
    assert d.free_runs is d.selection.free_runs
    assert d.decided is d.selection.decided
    assert d.derivatives == {"method": "savgol", "window_samples": 11}
    assert d.derivatives is not p.derivatives
    assert d.patch is None
    assert _diagnosed(monkeypatch, _loud_holdout()).channels[1:] == []


def test_without_a_config_the_default_selection_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    p = _loud_holdout()
    d = _diagnosed(monkeypatch, p, SelectConfig())
    plain = diagnose_problem(p)
    assert [f.effect for f in plain.findings] == [f.effect for f in d.findings]
    assert plain.holdout_after == d.holdout_after
    assert plain.findings[0].confidence == d.findings[0].confidence


def test_an_empty_residual_has_no_rmse() -> None:
    assert np.isnan(_rmse(np.zeros(0)))
    assert _rmse(np.array([3.0, -4.0])) == pytest.approx(np.sqrt(12.5))
