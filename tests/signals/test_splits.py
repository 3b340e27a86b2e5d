"""stratified_holdout: ⌈f·n⌉ sorted unique indices, spread evenly over both grid axes, seeded."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from signals.splits import stratified_holdout

GRID = [(r, c) for r in range(5) for c in range(10)]  # 5 rows × 10 columns


@pytest.mark.parametrize(("n", "fraction"), [(2, 0.5), (7, 0.3), (10, 0.2), (50, 0.2),
                                             (13, 0.61), (9, 0.01)])
def test_count_sorted_unique(n: int, fraction: float) -> None:
    cells = [(i % 3, i // 3) for i in range(n)]
    out = stratified_holdout(cells, fraction, seed=1)
    assert len(out) == min(n - 1, max(1, math.ceil(fraction * n)))
    assert out == sorted(set(out))
    assert all(0 <= i < n for i in out)


def test_ceil_of_exact_products() -> None:
    # 0.14 · 50 is 7.000000000000001 in floating point: still 7, not 8.
    assert len(stratified_holdout(GRID, 0.14, seed=0)) == 7
    assert len(stratified_holdout(GRID[:25], 0.28, seed=0)) == 7


@pytest.mark.parametrize("seed", range(6))
def test_grid_rows_and_columns_balanced(seed: int) -> None:
    out = stratified_holdout(GRID, 0.2, seed=seed)
    rows = Counter(GRID[i][0] for i in out)
    cols = Counter(GRID[i][1] for i in out)
    assert rows == dict.fromkeys(range(5), 2)
    assert cols == dict.fromkeys(range(10), 1)


def test_deterministic_per_seed_and_different_across_seeds() -> None:
    a = stratified_holdout(GRID, 0.2, seed=3)
    assert stratified_holdout(GRID, 0.2, seed=3) == a
    others = {tuple(stratified_holdout(GRID, 0.2, seed=s)) for s in range(10)}
    assert len(others) > 5


def test_uneven_rows() -> None:
    cells = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0)]
    out = stratified_holdout(cells, 0.4, seed=0)
    assert len(out) == 2
    assert {cells[i][0] for i in out} == {0, 1}  # one from each row


@pytest.mark.parametrize("fraction", [0.0, 1.0, -0.1, 1.5])
def test_fraction_outside_open_interval(fraction: float) -> None:
    with pytest.raises(ValueError, match=rf"^hold-out fraction must be in \(0, 1\), got "
                                         rf"{fraction}$"):
        stratified_holdout(GRID, fraction, seed=0)


@pytest.mark.parametrize("n", [0, 1])
def test_too_few_trials(n: int) -> None:
    with pytest.raises(ValueError, match=rf"^a hold-out needs at least 2 trials, got {n}$"):
        stratified_holdout(GRID[:n], 0.5, seed=0)
