"""trial_start: windows that reach back before a trial's first sample, taken from a zero state
(the trial's first W samples, scored on the same labels) instead of edge padding."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from signals.schema import Channel, SignalSchema
from signals.swab import SWAB
from training import formulations as fm
from training.data import TrialData, Windows
from training.trainer import starts_from_zero

T, LABELS = 3, 2
W = T + LABELS  # 5
LENGTHS = (9, 4, 7)  # the middle trial is shorter than a window: it keeps its padding


def trial(k: int, n: int) -> TrialData:
    """Inputs 100k + i (two features: +0 and −), labels 100k + i + 0.5, at sample i."""
    i = np.arange(n, dtype=np.float32)
    x = np.column_stack([100 * k + i, -(100 * k + i)]).astype(np.float32)
    y = (100 * k + i + 0.5).astype(np.float32)
    return TrialData(f"t{k}", x, y, y.astype(np.float64))


@pytest.fixture
def win() -> Windows:
    return Windows([trial(k, n) for k, n in enumerate(LENGTHS)], W)


def nan_eq(a: torch.Tensor, b: np.ndarray) -> None:
    np.testing.assert_array_equal(a.numpy(), b.astype(np.float32))


def test_start_windows_come_from_the_first_w_samples(win: Windows) -> None:
    rows = win.index(0, np.arange(9))  # every end of trial 0
    x, y = fm._zero_start_batch(win, rows, LABELS)
    assert x.shape == (9, W, 2)
    assert y.shape == (9, W)
    first = np.arange(W, dtype=np.float32)
    nan = np.nan
    for end in range(W - 1):  # 0 … 3: would reach back before sample 0
        nan_eq(x[end, :, 0], first)
        nan_eq(x[end, :, 1], -first)
        want = np.full(W, nan)
        lo = max(0, end - LABELS + 1)
        want[lo:end + 1] = first[lo:end + 1] + 0.5
        nan_eq(y[end], want)
    # Exactly: end 0 → label 0 only; end 1 → labels 0, 1; end 3 → labels 2, 3.
    nan_eq(y[0], np.array([0.5, nan, nan, nan, nan]))
    nan_eq(y[1], np.array([0.5, 1.5, nan, nan, nan]))
    nan_eq(y[3], np.array([nan, nan, 2.5, 3.5, nan]))
    for end in range(W - 1, 9):  # whole windows: unchanged, labels on the last two steps
        span = np.arange(end - W + 1, end + 1, dtype=np.float32)
        nan_eq(x[end, :, 0], span)
        nan_eq(y[end], np.array([nan, nan, nan, span[-2] + 0.5, span[-1] + 0.5]))


def test_short_trial_keeps_its_padded_windows(win: Windows) -> None:
    rows = win.index(1, np.arange(4))
    x, y = fm._zero_start_batch(win, rows, LABELS)
    px, py = win.batch(rows)
    torch.testing.assert_close(x, px)
    nan = np.nan
    nan_eq(y[0], np.array([nan, nan, nan, nan, 100.5]))  # padding has NaN labels
    nan_eq(y[3], np.array([nan, nan, nan, 102.5, 103.5]))
    nan_eq(y[:, -LABELS:], py[:, -LABELS:].numpy())


def test_offsets_of_later_trials(win: Windows) -> None:
    rows = win.index(2, np.array([2, 6]))
    x, y = fm._zero_start_batch(win, rows, LABELS)
    nan = np.nan
    nan_eq(x[0, :, 0], 200 + np.arange(W, dtype=np.float32))
    nan_eq(y[0], np.array([nan, 201.5, 202.5, nan, nan]))
    nan_eq(x[1, :, 0], 200 + np.arange(2, 7, dtype=np.float32))
    nan_eq(y[1], np.array([nan, nan, nan, 205.5, 206.5]))


def old_batches(win: Windows, rows: np.ndarray, batch: int, labels: int
                ) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The batches as seq_window_batches yielded them before zero_start existed."""
    out = []
    for k in range(0, len(rows), batch):
        x, y = win.batch(rows[k:k + batch])
        out.append((x, y[:, -labels:]))
    return out


@pytest.mark.parametrize("limit", [None, 7])
def test_zero_start_false_is_the_old_output(win: Windows, limit: int | None) -> None:
    rows = fm.window_ends(win, count=limit, rng=np.random.default_rng(5))
    got = list(fm.seq_window_batches(win, batch=4, labels=LABELS, rng=np.random.default_rng(5),
                                     limit=limit))
    want = old_batches(win, rows, 4, LABELS)
    assert len(got) == len(want) == -(-len(rows) // 4)
    for (gx, gy), (wx, wy) in zip(got, want, strict=True):
        torch.testing.assert_close(gx, wx, equal_nan=True)
        torch.testing.assert_close(gy, wy, equal_nan=True)
        assert gy.shape[1] == LABELS


def test_zero_start_true_batches_the_same_rows(win: Windows) -> None:
    rows = fm.window_ends(win, count=None, rng=np.random.default_rng(2))
    assert len(rows) == sum(LENGTHS)
    got = list(fm.seq_window_batches(win, batch=6, labels=LABELS, rng=np.random.default_rng(2),
                                     zero_start=True))
    assert len(got) == 4
    for k, (gx, gy) in enumerate(got):
        wx, wy = fm._zero_start_batch(win, rows[6 * k:6 * k + 6], LABELS)
        torch.testing.assert_close(gx, wx, equal_nan=True)
        torch.testing.assert_close(gy, wy, equal_nan=True)
    labelled = sum(int(torch.isfinite(y).sum()) for _, y in got)
    # Every window scores `labels` samples, except starts: end 0 scores one sample only
    # (trials 0 and 2), and trial 1's padded first window one real label.
    assert labelled == LABELS * sum(LENGTHS) - 3


def test_masked_loss_only_on_scored_samples(win: Windows) -> None:
    rows = win.index(0, np.array([0]))
    _, y = fm._zero_start_batch(win, rows, LABELS)
    out = torch.zeros_like(y)
    loss = fm.masked_mse(out[:, -y.shape[1]:], y)
    assert loss is not None
    assert float(loss) == pytest.approx(0.25)


RIG = SignalSchema("rig", (Channel("a", "V"),), Channel("f", "N"), 50.0, ("robot",))


def test_starts_from_zero() -> None:
    assert starts_from_zero("auto", SWAB) is False
    assert starts_from_zero("auto", RIG) is True
    assert starts_from_zero("pad", RIG) is False
    assert starts_from_zero("zero", SWAB) is True
    assert starts_from_zero("zero", RIG) is True
    with pytest.raises(ValueError, match=r"^trial_start 'first': expected auto, pad or zero$"):
        starts_from_zero("first", SWAB)
