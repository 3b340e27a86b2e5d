"""Data: normalisation from training trials only, strict splits, feature masks, windows."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from physics.dataset import Dataset
from physics.trial import FEATURES
from training.data import (
    ABLATIONS,
    Normalisation,
    TrialData,
    Windows,
    check_disjoint,
    load_splits,
    select_features,
    subset_entries,
)


def test_normalisation_uses_training_trials_only(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    x_train = np.concatenate([t.x for t in splits.train])
    np.testing.assert_allclose(x_train.mean(axis=0), 0.0, atol=1e-3)
    y_train = np.concatenate([t.y for t in splits.train])
    assert abs(float(np.nanmean(y_train))) < 1e-3
    # Validation trials are normalised with the training statistics, not their own.
    x_val = np.concatenate([t.x for t in splits.val])
    assert np.abs(x_val.mean(axis=0)).max() > 1e-3
    back = Normalisation.from_dict(splits.norm.to_dict())
    np.testing.assert_array_equal(back.x_mean, splits.norm.x_mean)
    assert back.x_mean.dtype == np.float32
    assert back.x_mean.shape == (24,)
    np.testing.assert_allclose(back.adc(back.y(np.array([10.0, 300.0]))), [10.0, 300.0],
                               rtol=1e-5)


def test_splits_are_trial_level_and_overlaps_are_refused(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    assert not {t.name for t in splits.train} & {t.name for t in splits.val}
    ds = Dataset(tiny_bench)
    train, val = ds.select(split="train"), ds.select(split="val")
    with pytest.raises(ValueError, match="appears in two splits"):
        check_disjoint(train, [*val, train[0]])
    with pytest.raises(ValueError, match="appears in two splits"):  # same content, new name
        check_disjoint(train, [replace(val[0], sha256=train[1].sha256)])


def test_fractions_of_56_trials_match_the_papers_counts() -> None:
    entries = list(range(56))
    counts = [len(subset_entries(entries, f, seed=0)) for f in (0.1, 0.15, 0.3, 0.5, 1.0)]
    assert counts == [5, 8, 16, 28, 56]
    assert subset_entries(entries, 0.1, seed=1) != subset_entries(entries, 0.1, seed=2)


def test_feature_masks_drop_whole_groups() -> None:
    assert select_features() == list(FEATURES)
    for name, groups in ABLATIONS.items():
        feats = select_features(groups)
        assert len(feats) == (24 if name == "full" else 18)
    assert "fz" not in select_features(("ft",))
    assert "dq3" not in select_features(("velocity",))
    with pytest.raises(ValueError, match="expected any of position, velocity, torque, ft"):
        select_features(("wrench",))


def test_ablation_splits_have_fewer_inputs(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench, drop=("torque",))
    assert splits.train[0].x.shape[1] == 18
    assert splits.norm.x_mean.shape == (18,)


def test_windows_end_at_the_sample_and_are_edge_padded() -> None:
    x = np.arange(10, dtype=np.float32).reshape(5, 2)
    y = np.array([np.nan, 1, 2, 3, 4], np.float32)
    trials = [TrialData("a", x, y, y.astype(np.float64)), TrialData("b", x + 100, y, y)]
    win = Windows(trials, 3)
    xb, yb = win.batch(win.index(1, np.array([0, 4])))
    np.testing.assert_array_equal(xb[0].numpy(), [[100, 101]] * 3)  # edge padding
    np.testing.assert_array_equal(xb[1].numpy(), x[2:5] + 100)
    assert np.isnan(yb[0, :2].numpy()).all()
    np.testing.assert_array_equal(win.ends(), [1, 2, 3, 4, 8, 9, 10, 11])
