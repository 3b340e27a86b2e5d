"""A trial's raw arrays and labelled count, and exactly what the stream and window encoders get."""

from __future__ import annotations

import numpy as np
import pandas as pd

from physics.trial import FEATURES, Trial
from runtime.adapt import stream_features, trial_arrays, window_features
from runtime.adapt.support import labelled_count
from tests.runtime.adapt.builders import CHANNELS, LABEL, FakeRuntime, frame


def test_trial_arrays_are_float32_inputs_and_a_float64_label() -> None:
    x = np.arange(12).reshape(4, 3)
    trial = Trial(frame=frame(x, np.array([1, 2, 3, 4])))  # an integer label column
    xs, y = trial_arrays(trial, CHANNELS, LABEL)
    assert xs.dtype == np.float32
    np.testing.assert_array_equal(xs, x)
    assert y.dtype == np.float64
    np.testing.assert_array_equal(y, [1.0, 2.0, 3.0, 4.0])


def test_trial_arrays_take_the_named_features_in_order() -> None:
    trial = Trial(frame=frame(np.arange(12).reshape(4, 3), np.zeros(4)))
    xs, _ = trial_arrays(trial, ("w", "u"), LABEL)
    np.testing.assert_array_equal(xs, [[2, 0], [5, 3], [8, 6], [11, 9]])


def test_a_trial_without_its_label_column_is_all_unlabelled() -> None:
    trial = Trial(frame=frame(np.ones((3, 3))))
    xs, y = trial_arrays(trial, CHANNELS, LABEL)
    assert xs.shape == (3, 3)
    assert y.dtype == np.float64
    assert y.shape == (3,)
    assert np.isnan(y).all()


def test_trial_arrays_default_to_the_swab_features_and_fsr() -> None:
    data = pd.DataFrame(np.arange(2 * len(FEATURES)).reshape(2, -1), columns=list(FEATURES))
    data["fsr"] = [5.0, np.nan]
    xs, y = trial_arrays(Trial(frame=data))
    assert xs.shape == (2, len(FEATURES))
    np.testing.assert_array_equal(y, [5.0, np.nan])


def test_labelled_count_counts_finite_labels_of_trials_that_have_the_column() -> None:
    trials = [Trial(frame=frame(np.ones((4, 3)), np.array([1.0, np.nan, 2.0, np.nan]))),
              Trial(frame=frame(np.ones((5, 3)))),
              Trial(frame=frame(np.ones((3, 3)), np.ones(3)))]
    assert labelled_count(trials, LABEL) == 5
    assert labelled_count(trials, "other") == 0


def test_stream_features_run_all_trials_in_one_zero_padded_batch(rt: FakeRuntime) -> None:
    a = np.arange(1, 7, dtype=np.float32).reshape(2, 3)
    b = np.arange(10, 22, dtype=np.float32).reshape(4, 3)
    feats = stream_features(rt, [a, b])
    [batch] = rt.streamed
    assert batch.dtype == np.float32
    expected = np.zeros((2, 4, 3), np.float32)
    expected[0, :2], expected[1] = a, b
    np.testing.assert_array_equal(batch, expected)
    assert [f.shape for f in feats] == [(2, 12), (4, 12)]
    np.testing.assert_allclose(feats[0], rt.stream_of(a), rtol=1e-6)
    np.testing.assert_allclose(feats[1], rt.stream_of(b), rtol=1e-6)


def test_stream_features_of_one_trial_and_of_none(rt: FakeRuntime) -> None:
    x = np.ones((3, 3), np.float32)
    [feats] = stream_features(rt, [x])
    assert feats.shape == (3, 12)
    assert rt.streamed[0].shape == (1, 3, 3)
    assert stream_features(rt, []) == []
    assert len(rt.streamed) == 1


class Windows:
    """An encoder that returns the windows it is given (to read them back)."""

    def encode(self, windows: np.ndarray) -> np.ndarray:
        return windows


def test_windows_end_at_each_sample_and_are_edge_padded_at_the_start() -> None:
    x = np.arange(10, dtype=np.float32).reshape(5, 2)  # row t is (2t, 2t + 1)
    got = window_features(Windows(), x, np.array([0, 2, 4]), 3)  # type: ignore[arg-type]
    assert got.shape == (3, 3, 2)
    assert got.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(got[0], x[[0, 0, 0]])
    np.testing.assert_array_equal(got[1], x[[0, 1, 2]])
    np.testing.assert_array_equal(got[2], x[[2, 3, 4]])


def test_a_window_of_one_sample_is_the_sample() -> None:
    x = np.arange(6, dtype=np.float32).reshape(3, 2)
    got = window_features(Windows(), x, np.array([1, 2]), 1)  # type: ignore[arg-type]
    np.testing.assert_array_equal(got, x[[1, 2]][:, None, :])
