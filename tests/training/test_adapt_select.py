"""Label-free context selection, the OOD score and conformal quantiles on known inputs."""

from __future__ import annotations

import math

import numpy as np

from runtime.conformal import conformal_quantile, coverage
from runtime.context_select import Selector, auroc, contact_segments


def test_selector_picks_the_nearest_context_and_flags_an_unknown_one() -> None:
    rng = np.random.default_rng(0)
    centres = {"a": np.zeros(6), "b": np.full(6, 3.0), "c": np.r_[np.full(3, -3.0), np.zeros(3)]}
    bank = {k: c + rng.normal(size=(30, 6)) for k, c in centres.items()}
    sel = Selector.fit(bank)
    for k, c in centres.items():
        query = c + rng.normal(size=(10, 6))
        assert sel.rank(query)[0] == k
        assert np.mean([s == k for s in sel.select(query)]) > 0.8
    # Scale-free: one descriptor in other units must not change the answer.
    scaled = {k: v * np.r_[1000.0, np.ones(5)] for k, v in bank.items()}
    assert Selector.fit(scaled).rank(centres["b"][None] * np.r_[1000.0, np.ones(5)])[0] == "b"
    known = Selector.fit({k: bank[k] for k in ("a", "b")})
    far = centres["c"] + rng.normal(size=(20, 6))
    near = centres["a"] + rng.normal(size=(20, 6))
    assert auroc(known.ood_score(far), known.ood_score(near)) > 0.9


def test_contact_segments_keep_the_pressed_half() -> None:
    x = np.zeros((1200, 3), np.float32)
    x[600:, 2] = 5.0  # pressed in the second half
    assert contact_segments(x, 300, [0, 1, 2]) == [(600, 900), (900, 1200)]
    assert contact_segments(x[:100], 300, [2]) == []


def test_conformal_quantile_and_coverage() -> None:
    r = np.arange(1.0, 10.0)  # n = 9: ⌈10·0.9⌉ = 9th smallest
    assert conformal_quantile(r, 0.1) == 9.0
    assert conformal_quantile(r[:3], 0.1) == math.inf  # too few residuals for 90 %
    y = np.zeros(10)
    assert coverage(y, np.r_[np.zeros(9), 5.0], 1.0) == 0.9
