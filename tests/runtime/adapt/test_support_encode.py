"""Encoding support trials once: which samples are kept, their features and labels, and pooling."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.adapt import AdaptationError, AdaptConfig, Support, combine, encode, encode_each
from signals import Trial
from tests.runtime.adapt.builders import (
    ENCODE_SECONDS,
    LABEL,
    WINDOW,
    Y_MEAN,
    Y_STD,
    Clock,
    FakeRuntime,
    labelled_trials,
)


def half_labelled(rt: FakeRuntime, k: int) -> list[Trial]:
    """K trials of 40 samples whose odd samples only are labelled (20 each)."""
    trials = labelled_trials(rt, k)
    for t in trials:
        t.frame.loc[::2, LABEL] = np.nan
    return trials


def test_every_labelled_sample_is_encoded_by_default(rt: FakeRuntime) -> None:
    trials = half_labelled(rt, 2)
    parts = encode_each(rt, trials, AdaptConfig())
    assert len(parts) == 2
    for part, trial in zip(parts, trials, strict=True):
        x = trial.frame.loc[:, ["u", "v", "w"]].to_numpy(np.float32)
        y = trial.frame[LABEL].to_numpy()
        assert part.features.dtype == np.float64
        np.testing.assert_allclose(part.features, rt.stream_of(x)[1::2], rtol=1e-6)
        np.testing.assert_array_equal(part.y_adc, y[1::2])
        np.testing.assert_allclose(part.y_norm, (y[1::2] - Y_MEAN) / Y_STD, rtol=1e-12)


def test_a_stride_keeps_every_stride_th_labelled_sample(rt: FakeRuntime) -> None:
    trials = half_labelled(rt, 1)
    [part] = encode_each(rt, trials, AdaptConfig(), stride=3)
    np.testing.assert_array_equal(part.y_adc, trials[0].frame[LABEL].to_numpy()[1::6])


def test_window_encoding_ends_a_window_at_each_labelled_sample(rt: FakeRuntime) -> None:
    trials = half_labelled(rt, 2)
    parts = encode_each(rt, trials, AdaptConfig(encoding="window", window=3))
    assert rt.streamed == []
    assert [w.shape for w in rt.windows] == [(20, 3, 3)] * 2
    x = trials[1].frame.loc[:, ["u", "v", "w"]].to_numpy(np.float32)
    np.testing.assert_array_equal(rt.windows[1][0], x[[0, 0, 1]])  # ends at sample 1
    np.testing.assert_allclose(parts[1].features, rt.encode(rt.windows[1]), rtol=1e-6)
    np.testing.assert_array_equal(parts[1].y_adc, trials[1].frame[LABEL].to_numpy()[1::2])


def test_window_encoding_defaults_to_the_artifacts_window(rt: FakeRuntime) -> None:
    encode_each(rt, half_labelled(rt, 1), AdaptConfig(encoding="window"))
    assert rt.windows[0].shape == (20, WINDOW, 3)


def test_an_unknown_encoding_is_refused(rt: FakeRuntime) -> None:
    cfg = AdaptConfig(encoding="bogus")  # type: ignore[arg-type]
    with pytest.raises(AdaptationError, match="unknown encoding 'bogus'; expected 'stream' or"):
        encode_each(rt, half_labelled(rt, 1), cfg)


@pytest.mark.parametrize(("encoding", "k", "each"), [
    ("stream", 1, ENCODE_SECONDS), ("stream", 2, ENCODE_SECONDS / 2),  # one batched pass
    ("window", 2, ENCODE_SECONDS),  # one pass a trial
])
def test_encode_seconds_are_the_encoder_time_per_trial(rt: FakeRuntime, clock: Clock,
                                                       encoding: str, k: int,
                                                       each: float) -> None:
    parts = encode_each(rt, half_labelled(rt, k), AdaptConfig(encoding=encoding))  # type: ignore[arg-type]
    assert [p.encode_seconds for p in parts] == [each] * k


def test_no_supports_combine_into_an_empty_one() -> None:
    empty = combine([])
    assert empty.features.shape == (0, 128)
    assert empty.y_norm.shape == (0,)
    assert empty.y_adc.shape == (0,)
    assert empty.encode_seconds == 0.0


def rows(start: int, n: int, seconds: float) -> Support:
    idx = np.arange(start, start + n, dtype=np.float64)
    return Support(features=np.repeat(idx[:, None], 2, axis=1), y_norm=idx / 10, y_adc=idx,
                   encode_seconds=seconds)


def test_combine_pools_supports_in_order_and_adds_their_encode_time() -> None:
    pooled = combine([rows(0, 3, 0.5), rows(10, 2, 0.25)])
    np.testing.assert_array_equal(pooled.y_adc, [0, 1, 2, 10, 11])
    np.testing.assert_array_equal(pooled.y_norm, [0, 0.1, 0.2, 1.0, 1.1])
    np.testing.assert_array_equal(pooled.features[:, 1], [0, 1, 2, 10, 11])
    assert pooled.encode_seconds == 0.75


@pytest.mark.parametrize(("max_rows", "kept"), [
    (0, [0, 1, 2, 3, 4, 10, 11, 12]), (8, [0, 1, 2, 3, 4, 10, 11, 12]),
    (4, [0, 2, 4, 10, 12]), (3, [0, 3, 10]),
])
def test_combine_strides_evenly_to_at_most_max_rows(max_rows: int, kept: list[int]) -> None:
    pooled = combine([rows(0, 5, 0.0), rows(10, 3, 0.0)], max_rows)
    np.testing.assert_array_equal(pooled.y_adc, kept)
    np.testing.assert_array_equal(pooled.features[:, 0], kept)
    np.testing.assert_array_equal(pooled.y_norm, np.asarray(kept) / 10)


@pytest.mark.parametrize(("max_rows", "n"), [(0, 60), (1000, 60), (60, 60), (25, 21), (1, 3)])
def test_encode_pools_the_labelled_samples_strided_to_max_rows(rt: FakeRuntime, max_rows: int,
                                                               n: int) -> None:
    trials = half_labelled(rt, 3)
    pooled = encode(rt, trials, AdaptConfig(max_rows=max_rows))
    stride = max(1, -(-60 // max_rows)) if max_rows else 1
    each = encode_each(rt, trials, AdaptConfig(), stride=stride)
    assert len(pooled.y_adc) == n
    np.testing.assert_array_equal(pooled.y_adc, np.concatenate([p.y_adc for p in each]))
    np.testing.assert_array_equal(pooled.features, np.concatenate([p.features for p in each]))
