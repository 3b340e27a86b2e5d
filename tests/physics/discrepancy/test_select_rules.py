"""The selection's rules at their thresholds: margin, bootstrap support, refit bar, look-alikes."""

from __future__ import annotations

import numpy as np
import pytest

from physics.discrepancy.effects import Context
from physics.discrepancy.fitting import Fit, base_of, fit_design
from physics.discrepancy.problem import Problem
from physics.discrepancy.select import (
    REFIT,
    SelectConfig,
    _boot,
    _fit_with,
    assemble,
    orientation,
    select,
)
from tests.physics.discrepancy.select_support import (
    N,
    Stub,
    noise,
    only,
    patchy,
    problem,
    stub,
)


def _cfg(*, min_gain: float = 0.03, min_support: float = 0.9) -> SelectConfig:
    return SelectConfig(min_gain=min_gain, min_support=min_support, n_boot=60, max_effects=1)


def _up(x: float) -> float:
    return float(np.nextafter(x, np.inf))


def _first_step(p: Problem, effects: list[Stub], *, refit: bool = False
                ) -> tuple[Fit, dict[str, Fit]]:
    """Return the nominal fit and each candidate's fit, computed as the first step does."""
    p.orient = orientation(p)
    nominal = fit_design(p, assemble(p, [], refit=False))
    base = base_of(p, assemble(p, [], refit=refit, physical=True))
    fits: dict[str, Fit] = {}
    for e in effects:
        ctx = Context(prob=p, orient=p.orient, prediction=nominal.prediction)
        fits[e.name] = min((_fit_with(p, base, [], v, refit) for v in e.bank(ctx)),
                           key=lambda f: f.cv_total)
    if refit:
        fits[REFIT] = fit_design(p, assemble(p, [], refit=True))
    return nominal, fits


def _gain(fit: Fit, current: Fit) -> float:
    return 1.0 - fit.cv_total / max(current.cv_total, 1e-300)


def _weak() -> tuple[Problem, Stub]:
    p = problem()
    p.y = 2.0 * p.x + 0.5 + 0.02 * np.sign(p.v) + noise(scale=0.05)
    return p, stub("alpha", np.sign(p.v))


def test_a_cut_exactly_at_the_margin_enters_and_one_just_above_does_not(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alpha = _weak()
    only(monkeypatch, alpha)
    nominal, fits = _first_step(p, [alpha])
    g = _gain(fits["alpha"], nominal)
    assert 0.05 < g < 0.9
    assert [s.effect for s in select(p, _cfg(min_gain=g, min_support=0.0)).steps] == ["alpha"]
    assert select(p, _cfg(min_gain=_up(g), min_support=0.0)).steps == []


def test_the_support_is_the_share_of_resamples_with_half_the_cut(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alpha = patchy()
    only(monkeypatch, alpha)
    nominal, fits = _first_step(p, [alpha])
    g = _gain(fits["alpha"], nominal)
    cfg = SelectConfig(min_gain=g, n_boot=200, max_effects=1)
    wins, support = _boot({"alpha": fits["alpha"].cv}, nominal.cv, cfg,
                          np.random.default_rng(cfg.seed))
    s = support["alpha"]
    assert 0.5 < s < 1.0
    assert 0.2 < wins["alpha"] < s
    took = select(p, SelectConfig(min_gain=g, min_support=s, n_boot=200, max_effects=1))
    assert [st.effect for st in took.steps] == ["alpha"]
    assert took.steps[0].confidence == wins["alpha"]
    miss = select(p, SelectConfig(min_gain=g, min_support=_up(s), n_boot=200, max_effects=1))
    assert miss.steps == []


def test_the_confidence_is_reproducible_for_a_seed(monkeypatch: pytest.MonkeyPatch) -> None:
    p, alpha = patchy()
    only(monkeypatch, alpha)
    nominal, fits = _first_step(p, [alpha])
    g = _gain(fits["alpha"], nominal)
    runs = [select(p, SelectConfig(min_gain=g, min_support=0.0, n_boot=200,
                                   max_effects=1, seed=seed)).steps[0].confidence
            for seed in (0, 0, 1)]
    assert runs[0] == runs[1] != runs[2]


def _refit_case() -> tuple[Problem, Stub]:
    """Return a spring off its nominal value and a term that is mostly that spring."""
    p = problem(refit={"spring": 1.5}, free=("offset",))
    p.y = 2.0 * p.x + 0.5 + 0.05 * np.sign(p.v) + noise()
    return p, stub("alpha", p.x + 0.02 * np.sign(p.v))


def test_a_refit_that_explains_as_much_is_preferred_to_a_new_term(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alpha = _refit_case()
    only(monkeypatch, alpha)
    nominal, fits = _first_step(p, [alpha], refit=True)
    top, pe = fits["alpha"], fits[REFIT]
    beyond = 1.0 - top.cv_total / max(pe.cv_total, 1e-300)
    g_pe = _gain(pe, nominal)
    assert top.cv_total < pe.cv_total
    assert 0.0 < beyond < g_pe
    # Beyond the refit by exactly the margin: the term stands; by less: the refit is named.
    assert select(p, _cfg(min_gain=beyond, min_support=0.0)).steps[0].effect == "alpha"
    step = select(p, _cfg(min_gain=_up(beyond), min_support=0.0)).steps[0]
    assert step.effect == REFIT
    # The refit beat every resample's winner: it never wins one, so the floor applies.
    assert step.confidence == 0.05
    assert step.runner_up == "alpha"


def test_the_refit_is_named_only_when_it_clears_the_margin_itself(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, alpha = _refit_case()
    only(monkeypatch, alpha)
    nominal, fits = _first_step(p, [alpha], refit=True)
    g_pe, g_top = _gain(fits[REFIT], nominal), _gain(fits["alpha"], nominal)
    beyond = 1.0 - fits["alpha"].cv_total / fits[REFIT].cv_total
    assert beyond < g_pe < g_top
    assert select(p, _cfg(min_gain=g_pe, min_support=0.0)).steps[0].effect == REFIT
    assert select(p, _cfg(min_gain=_up(g_pe), min_support=0.0)).steps[0].effect == "alpha"


def _twins() -> tuple[Problem, list[Stub]]:
    p = problem()
    f = np.sign(p.v)
    p.y = 2.0 * p.x + 0.5 + 0.3 * f + noise()
    rough = f + 0.6 * np.cos(np.arange(N) * 0.37)
    return p, [stub("alpha", f), stub("beta", rough), stub("gamma", np.cos(np.arange(N) * 1.1))]


def test_a_look_alike_within_the_margin_is_listed_and_one_at_the_margin_is_not(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, effects = _twins()
    only(monkeypatch, *effects)
    nominal, fits = _first_step(p, effects)
    ga, gb = _gain(fits["alpha"], nominal), _gain(fits["beta"], nominal)
    gap = abs(ga - gb)
    assert 0.0 < gap < gb < ga
    step = select(p, _cfg(min_gain=gap, min_support=0.0)).steps[0]
    assert (step.effect, step.alternatives) == ("alpha", [])
    step = select(p, _cfg(min_gain=_up(gap), min_support=0.0)).steps[0]
    assert [(k, g) for k, g, _ in step.alternatives] == [("beta", gb)]
    assert step.alternatives[0][2].cv_total == pytest.approx(fits["beta"].cv_total)
    assert step.runner_up == "beta"


def test_a_look_alike_must_clear_the_margin_itself(monkeypatch: pytest.MonkeyPatch) -> None:
    p, effects = _twins()
    only(monkeypatch, *effects)
    nominal, fits = _first_step(p, effects)
    gb = _gain(fits["beta"], nominal)
    step = select(p, _cfg(min_gain=gb, min_support=0.0)).steps[0]
    assert [k for k, _, _ in step.alternatives] == ["beta"]
    assert select(p, _cfg(min_gain=_up(gb), min_support=0.0)).steps[0].alternatives == []


def test_the_free_runs_of_the_three_best_candidates_are_reported(
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, effects = _twins()
    only(monkeypatch, *effects, stub("delta", np.cos(np.arange(N) * 2.1)))
    sel = select(p, _cfg())
    runs = sel.free_runs[0]
    assert len(runs) == 3
    assert "alpha" in runs
    assert "beta" in runs
    h = p.holdout_mask
    fit = sel.steps[0].fit
    expected = float(np.sqrt(np.mean((p.y - fit.prediction)[h] ** 2)))
    assert runs["alpha"] == round(expected, 6)
    assert sel.decided == ["equation error and free run"]
    assert sel.steps[0].decided_by == "equation error and free run"


def test_the_bootstrap_counts_wins_that_clear_the_margin_and_half_cuts() -> None:
    base = np.ones(4)
    cv = {"a": np.full(4, 0.5), "b": np.full(4, 0.75), "c": np.full(4, 0.8)}
    cfg = SelectConfig(min_gain=0.5, n_boot=30)
    wins, support = _boot(cv, base, cfg, np.random.default_rng(0))
    assert wins == {"a": 1.0, "b": 0.0, "c": 0.0}
    assert support == {"a": 1.0, "b": 1.0, "c": 0.0}
    # Both clear the margin, only the lower error wins the resample.
    wins, _ = _boot({"a": np.full(4, 0.2), "b": np.full(4, 0.1)}, base,
                    SelectConfig(min_gain=0.5, n_boot=30), np.random.default_rng(0))
    assert wins == {"a": 0.0, "b": 1.0}


def test_the_bootstrap_resamples_every_block() -> None:
    cfg = SelectConfig(min_gain=0.5, n_boot=400)
    base = np.array([1.0, 1.0])
    wins, support = _boot({"a": np.array([0.0, 1.0])}, base, cfg, np.random.default_rng(0))
    # Block 0 is drawn in about three resamples of four (gain ≥ 0.5 needs it).
    assert 0.65 < support["a"] < 0.85
    assert wins == support
    tiny = {"a": np.full(3, 0.5e-3)}
    _, support = _boot(tiny, np.full(3, 1e-3), SelectConfig(min_gain=0.5, n_boot=20),
                       np.random.default_rng(0))
    assert support == {"a": 1.0}


def test_the_bootstrap_scales_cuts_by_the_base_error_however_small() -> None:
    wins, support = _boot({"a": np.full(3, 0.5e-3)}, np.full(3, 1e-3),
                          SelectConfig(min_gain=0.9, n_boot=20), np.random.default_rng(0))
    assert wins == {"a": 0.0}  # a cut of 50 %, not of 99.9 %
    assert support == {"a": 1.0}
