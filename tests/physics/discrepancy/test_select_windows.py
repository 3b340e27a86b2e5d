"""Scores from elsewhere: the lag's own derivative window, the free run, the load events."""

from __future__ import annotations

import numpy as np
import pytest

from physics.discrepancy.fitting import fit_design
from physics.discrepancy.problem import Problem
from physics.discrepancy.select import SelectConfig, assemble, select
from tests.physics.discrepancy.select_support import (
    N,
    first_variant,
    memory_look_alikes,
    noise,
    only,
    problem,
    stub,
)

LAG = np.cos(np.arange(N) * 0.05)


def _windows(amp: float, scale: float = 0.01, refit: dict[str, float] | None = None
             ) -> tuple[Problem, Problem]:
    """Return a problem whose derivatives are smeared and its alternative with the right ones."""
    free = ("offset",) if refit else ("spring", "offset")
    p, alt = problem(refit=refit, free=free), problem(refit=refit, free=free)
    smeared = np.roll(p.x, 8)
    if refit:
        p.refit.matrix[:, 0] = smeared
        p.base = refit["spring"] * smeared
    else:
        p.free.matrix[:, 0] = smeared
    p.y = 2.0 * alt.x + 0.5 + amp * LAG + noise(scale=scale)
    alt.y = p.y.copy()
    p.alt = alt
    return p, alt


def _boundary(nominal: float, fit: float, g: float) -> tuple[float, float]:
    """Return the largest margin whose bar (1 − margin) × nominal a fit meets, and the next."""
    mg = g
    while (1.0 - mg) * nominal < fit:
        mg = float(np.nextafter(mg, -np.inf))
    while (1.0 - float(np.nextafter(mg, np.inf))) * nominal >= fit:
        mg = float(np.nextafter(mg, np.inf))
    up = float(np.nextafter(mg, np.inf))
    assert (1.0 - up) * nominal < fit <= (1.0 - mg) * nominal
    return mg, up


def test_a_lag_that_wins_on_its_own_window_moves_the_later_steps_there(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alt = _windows(0.3)
    lag = stub("lag", -LAG, lag_window=True)
    only(monkeypatch, lag, stub("other", np.cos(np.arange(N) * 1.7)))
    p.y, alt.y = -p.y, -alt.y
    sel = select(p, SelectConfig(n_boot=60, max_effects=2))
    assert sel.steps[0].effect == "lag"
    assert sel.prob is alt
    assert alt.orient == -1.0
    ref = fit_design(alt, assemble(alt, [first_variant(lag, alt)], refit=False))
    assert sel.steps[0].fit.cv_total == pytest.approx(ref.cv_total)
    # The window's bank saw the nominal prediction; the next step is scored on the window.
    assert [c.prob is alt for c in lag.seen[:2]] == [False, True]
    np.testing.assert_array_equal(lag.seen[1].prediction, sel.nominal.prediction)
    assert lag.seen[1].orient == -1.0


def test_the_lag_window_is_tried_only_in_the_first_step(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alt = _windows(0.05)
    strong = np.sign(p.v)
    p.y = p.y + 0.5 * strong
    alt.y = p.y.copy()
    lag = stub("lag", LAG, lag_window=True)
    only(monkeypatch, stub("alpha", strong), lag)
    sel = select(p, SelectConfig(n_boot=60, max_effects=2))
    assert sel.steps[0].effect == "alpha"
    # The lag scored best on its window in step 1, but another effect won: no move.
    assert sel.prob is p
    assert [c.prob is alt for c in lag.seen] == [False, True, False]


def test_the_window_must_beat_its_own_nominal_fit_by_the_margin(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alt = _windows(0.012, scale=0.02)
    lag = stub("lag", LAG, lag_window=True)
    only(monkeypatch, lag)
    nominal = fit_design(alt, assemble(alt, [], refit=False)).cv_total
    with_lag = fit_design(alt, assemble(alt, [first_variant(lag, alt)], refit=False)).cv_total
    g = 1.0 - with_lag / nominal
    assert 0.05 < g < 0.5
    mg, up = _boundary(nominal, with_lag, g)
    assert select(p, SelectConfig(n_boot=60, max_effects=1, min_gain=mg,
                                  min_support=0.0)).prob is alt
    assert select(p, SelectConfig(n_boot=60, max_effects=1, min_gain=up,
                                  min_support=0.0)).prob is p


def test_with_a_prefilter_the_free_run_may_overrule_a_close_winner(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    f, g = np.sign(p.v), np.tanh(3.0 * p.v)
    p.y = 2.0 * p.x + 0.5 + 0.3 * f + noise()
    only(monkeypatch, stub("alpha", f), stub("beta", g))
    cfg = SelectConfig(n_boot=60, max_effects=1, min_gain=0.5)
    plain = select(p, cfg)
    assert plain.steps[0].effect == "alpha"
    assert plain.decided == ["equation error and free run"]
    # Run from the input alone (unfiltered), beta's prediction is the right one.
    p.raw = problem(2.0 * p.x + 0.5 + 0.3 * g)
    sel = select(p, cfg)
    assert sel.steps[0].effect == "beta"
    assert sel.decided == ["free run"]
    assert sel.steps[0].decided_by == "free run"
    assert sel.free_runs[0]["beta"] < sel.free_runs[0]["alpha"]


def test_the_free_run_rebuilds_each_candidate_with_the_refit_terms(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem(refit={"spring": 1.5}, free=("offset",))
    f = np.sign(p.v)
    p.y = 2.0 * p.x + 0.5 + 0.3 * f + noise()
    p.raw = problem(p.y.copy(), refit={"spring": 1.5}, free=("offset",))
    only(monkeypatch, stub("alpha", f), stub("beta", np.cos(np.arange(N))))
    sel = select(p, SelectConfig(n_boot=60, max_effects=1))
    assert set(sel.free_runs[0]) == {"alpha", "beta", "parameter_error"}
    assert all(np.isfinite(v) for v in sel.free_runs[0].values()), sel.free_runs


def test_memory_look_alikes_are_weighed_by_the_load_events(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = memory_look_alikes(monkeypatch)
    sel = select(p, SelectConfig(n_boot=60, max_effects=1))
    step = sel.steps[0]
    # One decay from the record's start: the load events cannot tell the two apart, so the
    # time-only look-alike is listed beside the winner whatever the margin.
    assert step.effect == "alpha"
    assert "neither anchoring" in step.anchor
    assert step.unseparated == ["beta"]
    assert [k for k, _, _ in step.alternatives] == ["beta"]


def test_with_refit_terms_the_window_is_scored_with_them_and_against_them(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alt = _windows(0.012, scale=0.02, refit={"spring": 1.5})
    lag = stub("lag", LAG, lag_window=True)
    only(monkeypatch, lag)
    nominal = fit_design(alt, assemble(alt, [], refit=True)).cv_total
    with_lag = fit_design(alt, assemble(alt, [first_variant(lag, alt)], refit=True)).cv_total
    mg, up = _boundary(nominal, with_lag, 1.0 - with_lag / nominal)
    took = select(p, SelectConfig(n_boot=60, max_effects=1, min_gain=mg, min_support=0.0))
    assert took.prob is alt
    assert took.steps[0].fit.design.labels == ["offset", "refit:spring", "lag:w0"]
    missed = select(p, SelectConfig(n_boot=60, max_effects=1, min_gain=up, min_support=0.0))
    assert missed.prob is p


def test_a_variant_that_misses_the_bar_on_the_window_does_not_end_the_search(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alt = _windows(0.3)
    only(monkeypatch, stub("lag", np.cos(np.arange(N) * 1.7), LAG, lag_window=True))
    sel = select(p, SelectConfig(n_boot=60, max_effects=1))
    assert sel.prob is alt
    assert sel.steps[0].variant is not None
    assert sel.steps[0].variant.params == {"i": 1}


def test_the_window_is_taken_only_when_it_fits_better_than_the_record_itself(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alt = problem(), problem()
    alt.free.matrix[:, 0] = np.roll(alt.x, 8)  # here the window's derivatives are the worse
    p.y = 2.0 * p.x + 0.5 + 0.3 * LAG + noise()
    alt.y = p.y.copy()
    p.alt = alt
    lag = stub("lag", LAG, lag_window=True)
    only(monkeypatch, lag)
    on_window = fit_design(alt, assemble(alt, [first_variant(lag, alt)], refit=False)).cv_total
    bar = 0.97 * fit_design(alt, assemble(alt, [], refit=False)).cv_total
    on_record = fit_design(p, assemble(p, [first_variant(lag, p)], refit=False)).cv_total
    assert on_record < on_window <= bar
    assert select(p, SelectConfig(n_boot=60, max_effects=1)).prob is p


def test_a_window_that_only_ties_the_record_is_not_taken(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p = problem()
    p.y = 2.0 * np.roll(p.x, 8) + 0.5 + noise()
    alt = problem(p.y.copy())
    p.alt = alt
    only(monkeypatch, stub("lag", LAG, lag_window=True,
                           transform=lambda s: np.roll(s, 8, axis=0)))
    sel = select(p, SelectConfig(n_boot=60, max_effects=1))
    assert sel.steps[0].effect == "lag"
    assert sel.prob is p
