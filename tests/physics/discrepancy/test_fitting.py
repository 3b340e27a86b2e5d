"""The Gram-matrix cross-validation equals direct least squares; bounds hold."""

from __future__ import annotations

import numpy as np

from physics.discrepancy.fitting import Design, fit_design, solve
from physics.discrepancy.problem import Problem, Terms, make_blocks


def _problem(n: int = 4000) -> Problem:
    rng = np.random.default_rng(1)
    block, hold, train, fold = make_blocks([n], 0.25)
    y = rng.normal(size=n)
    z = np.zeros(n)
    t = np.arange(n, dtype=np.float64) * 0.01
    return Problem(files=["a"], file_id=np.zeros(n, dtype=np.int64), t=t,
                   dt=0.01, y=y, base=z, free=Terms.empty(n), refit=Terms.empty(n), x=z, v=z,
                   a=z, normal=None, phase=None, block=block, holdout_blocks=hold,
                   train_blocks=train, fold=fold)


def test_blocks_spread_holdout_and_fold_the_rest() -> None:
    block, hold, train, fold = make_blocks([10_000, 6000], 0.25)
    assert len(np.intersect1d(hold, train)) == 0
    assert abs(len(hold) / (len(hold) + len(train)) - 0.25) < 0.05
    assert set(fold.tolist()) == {0, 1, 2, 3, 4}
    assert np.all(np.diff(block) >= 0)


def test_training_fit_matches_lstsq_and_bounds_are_kept() -> None:
    prob = _problem()
    rng = np.random.default_rng(2)
    A = rng.normal(size=(prob.n, 3))
    prob.y = A @ np.array([1.0, -2.0, 0.5]) + 0.1 * rng.normal(size=prob.n)
    free = Design(A=A, target=prob.y, offset=np.zeros(prob.n), lb=np.full(3, -np.inf),
                  ub=np.full(3, np.inf), labels=["a", "b", "c"])
    fit = fit_design(prob, free)
    train = ~prob.holdout_mask
    ref, *_ = np.linalg.lstsq(A[train], prob.y[train], rcond=None)
    np.testing.assert_allclose(fit.w, ref, rtol=1e-5)
    assert fit.cv.shape == prob.train_blocks.shape
    G, g = A.T @ A, A.T @ prob.y
    w = solve(G, g, np.array([0.0, 0.0, 0.0]), np.full(3, np.inf))
    assert np.all(w >= -1e-12)
    assert w[1] < 1e-9
