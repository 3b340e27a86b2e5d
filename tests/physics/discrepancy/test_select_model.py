"""The model a selection step fits: its sign convention, bounds, columns and labels."""

from __future__ import annotations

import numpy as np
import pytest

from physics.discrepancy.effects import Variant
from physics.discrepancy.fitting import base_of, fit_design
from physics.discrepancy.select import PASSIVE, _fit_with, _nominal_bounds, assemble, orientation
from tests.physics.discrepancy.select_support import N, noise, problem

INF = np.inf


def _column(name: str, lb: float = 0.0, power: int = 3) -> Variant:
    p = problem()
    return Variant(effect=name, label=name, cols=np.column_stack([np.sign(p.v), p.x**power]),
                   lb=np.array([lb, -INF]), ub=np.array([INF, INF]), names=["a", "b"])


def _doubling() -> Variant:
    return Variant(effect="gain", label="gain", cols=np.zeros((N, 0)), lb=np.zeros(0),
                   ub=np.zeros(0), names=[], transform=lambda s: 2.0 * s)


def test_the_sign_follows_the_passive_term_that_carries_most_of_the_signal() -> None:
    p = problem(free=("mass", "damper", "spring", "offset"))
    p.y = -2.0 * p.x + 0.01 * p.v + 0.3
    assert orientation(p) == -1.0
    p.y = 2.0 * p.x - 0.01 * p.v
    assert orientation(p) == 1.0
    # Weighed by coefficient × spread of its column, not by the coefficient alone.
    p.y = -1.0 * p.x + 0.5 * p.v
    assert float(np.std(p.v)) * 0.5 > float(np.std(p.x))
    assert orientation(p) == 1.0
    p.y = -1.0 * p.x + 0.0001 * p.a
    assert orientation(p) == -1.0
    p.y = 1e-4 * p.x - 0.05 * p.a
    assert orientation(p) == -1.0


def test_the_refit_terms_count_for_the_sign_too() -> None:
    p = problem(refit={"spring": 1.0}, free=("offset",))
    p.y = -3.0 * p.x
    assert orientation(p) == -1.0


def test_without_passive_terms_or_any_terms_the_sign_is_positive() -> None:
    p = problem(free=("offset",))
    p.y = -5.0 * np.ones(N)
    assert orientation(p) == 1.0
    p = problem(free=())
    p.y = -p.x
    assert orientation(p) == 1.0


def test_a_signal_with_no_passive_content_counts_as_positive() -> None:
    p = problem(free=("spring",))
    assert orientation(p) == 1.0  # y = 0: the coefficient is 0, not negative


def test_a_single_passive_column_sets_the_sign() -> None:
    p = problem(free=("spring",))
    p.y = -p.x
    assert orientation(p) == -1.0


def test_the_bound_follows_the_sign_of_the_orientation_only() -> None:
    p = problem(refit={"damper": 3.0}, free=("spring",))
    p.orient = 0.5
    (lb,), (ub,) = _nominal_bounds(p, True, True)
    np.testing.assert_array_equal(lb, [0.0, -3.0])
    np.testing.assert_array_equal(ub, [INF, INF])
    p.orient = 0.0  # no sign known: no passive bound
    (lb,), (ub,) = _nominal_bounds(p, True, True)
    np.testing.assert_array_equal(lb, [-INF, -INF])
    np.testing.assert_array_equal(ub, [INF, INF])


def test_passive_nominal_terms_keep_their_physical_sign() -> None:
    p = problem(refit={"damper": 3.0, "offset": 1.0},
                free=("mass", "damper", "spring", "offset"))
    assert PASSIVE == ("mass", "damper", "spring")
    p.orient = 1.0
    (lb,), (ub,) = _nominal_bounds(p, True, True)
    np.testing.assert_array_equal(lb, [0.0, 0.0, 0.0, -INF, -3.0, -INF])
    np.testing.assert_array_equal(ub, [INF] * 6)
    p.orient = -1.0
    (lb,), (ub,) = _nominal_bounds(p, True, True)
    np.testing.assert_array_equal(lb, [-INF] * 6)
    np.testing.assert_array_equal(ub, [0.0, 0.0, 0.0, INF, -3.0, INF])
    (lb,), (ub,) = _nominal_bounds(p, False, True)
    np.testing.assert_array_equal(ub, [0.0, 0.0, 0.0, INF])
    for refit in (True, False):
        (lb,), (ub,) = _nominal_bounds(p, refit, False)
        assert np.all(np.isinf(lb))
        assert np.all(np.isinf(ub))
        assert len(lb) == 4 + 2 * refit


def test_the_design_stacks_nominal_refit_and_effect_columns_with_their_labels() -> None:
    p = problem(2.0 * problem().x + 1.0, refit={"damper": 3.0}, free=("spring", "offset"))
    p.orient = 1.0
    var = _column("alpha", lb=-1.0)
    d = assemble(p, [var], refit=True)
    assert d.labels == ["spring", "offset", "refit:damper", "alpha:a", "alpha:b"]
    np.testing.assert_array_equal(d.A, np.column_stack([p.free.matrix, p.refit.matrix,
                                                        var.cols]))
    np.testing.assert_array_equal(d.lb, [0.0, -INF, -3.0, -1.0, -INF])
    np.testing.assert_array_equal(d.ub, [INF] * 5)
    np.testing.assert_array_equal(d.offset, p.base)
    np.testing.assert_array_equal(d.target, p.y - p.base)
    plain = assemble(p, [], refit=False)
    assert plain.labels == ["spring", "offset"]
    assert plain.A.shape == (N, 2)
    # Passive terms are bounded in the plain nominal fit too, unless asked otherwise.
    np.testing.assert_array_equal(plain.lb, [0.0, -INF])
    assert np.all(np.isinf(assemble(p, [], refit=False, physical=False).lb))


def test_a_design_without_any_column_is_empty() -> None:
    p = problem(free=())
    d = assemble(p, [], refit=False)
    assert d.A.shape == (N, 0)
    assert d.labels == []


def test_a_transform_acts_on_the_offset_and_every_column() -> None:
    p = problem(3.0 * problem().x, refit={"damper": 3.0}, free=("spring",))
    d = assemble(p, [_doubling()], refit=True)
    np.testing.assert_allclose(d.offset, 2.0 * p.base)
    np.testing.assert_allclose(d.A, 2.0 * np.column_stack([p.free.matrix, p.refit.matrix]))
    np.testing.assert_allclose(d.target, p.y - 2.0 * p.base)


def test_a_transform_is_applied_to_each_file_on_its_own() -> None:
    p = problem(problem().x, free=("spring",))
    p.file_id = (np.arange(N) >= N // 2).astype(np.int64)
    lagged = Variant(effect="lag", label="lag", cols=np.zeros((N, 0)), lb=np.zeros(0),
                     ub=np.zeros(0), names=[], transform=lambda s: s - s[0])
    d = assemble(p, [lagged], refit=False)
    half = N // 2
    np.testing.assert_allclose(d.A[:half, 0], p.x[:half] - p.x[0])
    np.testing.assert_allclose(d.A[half:, 0], p.x[half:] - p.x[half])


@pytest.mark.parametrize("refit", [False, True])
def test_a_column_variant_fitted_on_the_base_grams_equals_the_full_fit(refit: bool) -> None:
    p = problem(refit={"damper": 3.0}, free=("spring", "offset"))
    p.y = 2.0 * p.x + 3.2 * p.v + 0.4 * np.sign(p.v) + noise()
    p.orient = 1.0
    chosen = [Variant(effect="beta", label="beta", cols=(p.x**2)[:, None], lb=np.zeros(1),
                      ub=np.full(1, INF), names=["c"])]
    var = _column("alpha")
    base = base_of(p, assemble(p, chosen, refit=refit))
    got = _fit_with(p, base, chosen, var, refit)
    ref = fit_design(p, assemble(p, [*chosen, var], refit=refit))
    assert got.design.labels == ref.design.labels
    assert got.design.labels[-2:] == ["alpha:a", "alpha:b"]
    np.testing.assert_allclose(got.w, ref.w, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(got.cv, ref.cv, rtol=1e-6)
    np.testing.assert_allclose(got.prediction, ref.prediction, rtol=1e-6, atol=1e-9)


def test_a_transform_variant_or_one_chosen_before_is_fitted_on_the_whole_design() -> None:
    p = problem(free=("spring", "offset"))
    p.y = 4.0 * p.x + 1.0 + noise()
    p.orient = 1.0
    base = base_of(p, assemble(p, [], refit=False))
    got = _fit_with(p, base, [], _doubling(), False)
    ref = fit_design(p, assemble(p, [_doubling()], refit=False))
    np.testing.assert_allclose(got.w, ref.w)
    np.testing.assert_allclose(got.w, [2.0, 0.5], rtol=1e-2)
    base = base_of(p, assemble(p, [_doubling()], refit=False))
    got = _fit_with(p, base, [_doubling()], _column("alpha"), False)
    ref = fit_design(p, assemble(p, [_doubling(), _column("alpha")], refit=False))
    np.testing.assert_allclose(got.prediction, ref.prediction)
    assert got.design.labels == ["spring", "offset", "alpha:a", "alpha:b"]


def test_a_transform_variant_keeps_the_refit_columns() -> None:
    p = problem(refit={"damper": 3.0}, free=("spring",))
    p.y = 4.0 * p.x + noise()
    p.orient = 1.0
    base = base_of(p, assemble(p, [], refit=True))
    got = _fit_with(p, base, [], _doubling(), True)
    assert got.design.labels == ["spring", "refit:damper"]


def test_column_variants_after_column_variants_reuse_the_base_grams() -> None:
    p = problem(free=("spring", "offset"))
    p.y = 4.0 * p.x + 1.0 + noise()
    p.orient = 1.0
    chosen = [_column("beta", power=2)]
    base = base_of(p, assemble(p, chosen, refit=False))
    got = _fit_with(p, base, chosen, _column("alpha"), False)
    assert got.design.A.shape == (0, 6)  # the Gram route keeps no design matrix
    assert got.design.offset is base.design.offset
