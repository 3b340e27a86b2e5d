"""How each kind of architecture is trained and evaluated without wasted work.

* ``stream`` (LSTM): long segments of each trial, processed in chunks with the state
  carried between chunks (truncated BPTT) and a loss at every step after a burn-in, so
  a labelled sample costs one LSTM step per epoch, and the model is trained the way the
  server runs it (state carried through a whole trial).
* ``conv`` (causal CNN/TCN): a chunk of L outputs costs one convolution over L + R − 1
  samples (R = receptive field) instead of L separate windows.
* ``window`` (MLP, Transformer, and the naive LSTM baseline): one forward per window.
* ``seqwin`` (the shared recipe for sequence models, LSTM/CNN/TCN): overlapping windows
  from random training trials like ``window``, but W = burn-in + K samples long with a
  loss on each of the last K steps, so one forward pass yields K labels instead of one.

Each ``*_batches`` generator yields (inputs, labels, loss-slice) work items; evaluation
functions return per-trial normalised predictions at the labelled samples.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from training.data import TrialData, Windows


@dataclass
class Prediction:
    """Normalised predictions of one trial at samples ``t``."""

    t: np.ndarray  # (n,) sample indices
    y_norm: np.ndarray  # (n,) normalised predictions


def masked_mse(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor | None:
    """Return the MSE over finite targets, or None if there are none."""
    mask = torch.isfinite(target)
    if not bool(mask.any()):
        return None
    return ((pred[mask] - target[mask]) ** 2).mean()


# ---------------------------------------------------------------- stream (recurrent)


def stream_segments(trials: Sequence[TrialData], seg_len: int, rng: np.random.Generator
                    ) -> list[tuple[int, int, int]]:
    """Cut every trial into segments of ``seg_len`` at a random phase: (trial, start, end)."""
    segs = []
    for i, tr in enumerate(trials):
        n = len(tr)
        cuts = [0, *range(int(rng.integers(1, seg_len + 1)), n, seg_len), n]
        segs += [(i, a, b) for a, b in itertools.pairwise(cuts) if b > a]
    order = rng.permutation(len(segs))
    return [segs[k] for k in order]


def stream_batches(trials: Sequence[TrialData], *, batch: int, seg_len: int, chunk: int,
                   burn_in: int, rng: np.random.Generator
                   ) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    """Yield padded segment batches (B, L, F) and labels (B, L) with burn-in masked."""
    segs = stream_segments(trials, seg_len, rng)
    n_feat = trials[0].x.shape[1]
    for k in range(0, len(segs), batch):
        group = segs[k:k + batch]
        L = max(b - a for _, a, b in group)
        x = np.zeros((len(group), L, n_feat), np.float32)
        y = np.full((len(group), L), np.nan, np.float32)
        for j, (i, a, b) in enumerate(group):
            x[j, : b - a] = trials[i].x[a:b]
            y[j, : b - a] = trials[i].y[a:b]
            if a > 0:
                # A segment that starts mid-trial starts from a wrong (zero) state: its
                # first steps only warm the state up.
                y[j, :burn_in] = np.nan
        yield torch.from_numpy(x), torch.from_numpy(y)


def tbptt_chunks(x: torch.Tensor, y: torch.Tensor, chunk: int
                 ) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    """Split a segment batch along time into chunks (the caller carries the state)."""
    for c in range(0, x.shape[1], chunk):
        yield x[:, c:c + chunk], y[:, c:c + chunk]


@torch.no_grad()
def predict_stream(model: Any, trials: Sequence[TrialData], chunk: int = 3000
                   ) -> list[Prediction]:
    """Run the recurrent model through each whole trial from a zero state."""
    out = []
    for tr in trials:
        x = torch.from_numpy(tr.x).unsqueeze(0)
        state = None
        parts = []
        for c in range(0, x.shape[1], chunk):
            p, state = model.forward_seq(x[:, c:c + chunk], state)
            parts.append(p[0])
        pred = torch.cat(parts).numpy()
        t = tr.labelled
        out.append(Prediction(t, pred[t]))
    return out


# ---------------------------------------------------------------- conv (causal)


def conv_batches(trials: Sequence[TrialData], *, batch: int, chunk: int, field: int,
                 rng: np.random.Generator, windows: Windows | None = None
                 ) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    """Yield chunks (B, chunk + field − 1, F) and labels of their last ``chunk`` steps."""
    win = windows or Windows(trials, chunk + field - 1)
    rows = []
    for i, tr in enumerate(trials):
        ends = np.arange(int(rng.integers(0, chunk)), len(tr), chunk)
        rows.append(win.index(i, ends))
    all_rows = rng.permutation(np.concatenate(rows))
    for k in range(0, len(all_rows), batch):
        x, y = win.batch(all_rows[k:k + batch])
        yield x, y[:, field - 1:]


@torch.no_grad()
def predict_conv(model: Any, trials: Sequence[TrialData]) -> list[Prediction]:
    """Run the causal model over each whole (edge-padded) trial in one pass."""
    field = int(model.receptive_field)
    out = []
    for tr in trials:
        x = np.concatenate([np.repeat(tr.x[:1], field - 1, axis=0), tr.x])
        pred = model.forward_seq(torch.from_numpy(x).unsqueeze(0))[0, field - 1:].numpy()
        t = tr.labelled
        out.append(Prediction(t, pred[t]))
    return out


# ---------------------------------------------------------------- window (one per window)


def window_batches(win: Windows, *, batch: int, stride: int, rng: np.random.Generator,
                   limit: int | None = None
                   ) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    """Yield window batches (B, T, F) and their end labels (B,) in random order."""
    rows = []
    for i, tr in enumerate(win.trials):
        lab = tr.labelled
        rows.append(win.index(i, lab[int(rng.integers(0, stride))::stride]))
    all_rows = rng.permutation(np.concatenate(rows))
    if limit is not None:
        all_rows = all_rows[:limit]
    for k in range(0, len(all_rows), batch):
        x, y = win.batch(all_rows[k:k + batch])
        yield x, y[:, -1]


def window_ends(win: Windows, *, count: int | None, rng: np.random.Generator) -> np.ndarray:
    """Return the rows of ``count`` windows drawn at random (without replacement) from all
    windows ending at a labelled sample of any training trial (None: all, shuffled).

    Drawing over all windows at once is drawing a random trial (weighted by its length)
    and a random position in it, the paper's "overlapping windows from random trials".
    """
    rows = win.ends(stride=1)
    if count is None or count >= len(rows):
        return rng.permutation(rows)
    out: np.ndarray = rng.choice(rows, size=count, replace=False)
    return out


def seq_window_batches(win: Windows, *, batch: int, labels: int, rng: np.random.Generator,
                       limit: int | None = None, zero_start: bool = False
                       ) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    """Yield windows (B, W, F) and the labels of their last ``labels`` steps (B, labels).

    ``win`` holds windows of W = burn-in + labels samples; the first W − labels steps of
    each window only warm the model's state (or fill its receptive field) up.

    ``zero_start``: a window that would reach back before its trial's first sample (the
    edge-padded ones) is replaced by the trial's first W samples, scored on the ``labels``
    steps ending at the same sample; the labels then span all W steps (NaN where unscored).
    A recurrent model served as a stream starts from a zero state at a trial's first sample,
    so it must learn to estimate from there: recordings that start mid-motion under load
    (the instrument rig) are otherwise scored on a start the model never saw in training.
    """
    rows = window_ends(win, count=limit, rng=rng)
    for k in range(0, len(rows), batch):
        part = rows[k:k + batch]
        if not zero_start:
            x, y = win.batch(part)
            yield x, y[:, -labels:]
            continue
        yield _zero_start_batch(win, part, labels)


def _zero_start_batch(win: Windows, rows: np.ndarray, labels: int
                      ) -> tuple[torch.Tensor, torch.Tensor]:
    """Windows of ``rows`` with trial starts taken from a zero state (see seq_window_batches)."""
    W = win.W
    offsets = np.asarray(win.offsets)
    trial = np.searchsorted(offsets, rows, side="right") - 1
    end = rows - offsets[trial]  # the window's last sample, as an index into its trial
    lengths = np.array([len(t) for t in win.trials])
    starts = (end < W - 1) & (lengths[trial] >= W)
    src = np.where(starts, offsets[trial] + W - 1, rows)  # the trial's first W samples
    x, y_src = win.batch(src)
    y = torch.full_like(y_src, float("nan"))
    y[:, -labels:] = y_src[:, -labels:]
    for b in np.flatnonzero(starts):
        lo, hi = max(0, int(end[b]) - labels + 1), int(end[b]) + 1
        y[b] = float("nan")
        y[b, lo:hi] = y_src[b, lo:hi]
    return x, y


@torch.no_grad()
def predict_windows(model: nn.Module, trials: Sequence[TrialData], T: int, *,
                    stride: int = 1, batch: int = 2048) -> list[Prediction]:
    """Predict each trial from fresh windows of T ending at every ``stride``-th label."""
    win = Windows(trials, T)
    out = []
    for i, tr in enumerate(trials):
        t = tr.labelled[::stride]
        rows = win.index(i, t)
        preds = [model(win.batch(rows[k:k + batch])[0]) for k in range(0, len(rows), batch)]
        y = torch.cat(preds).numpy() if preds else np.zeros(0, np.float32)
        out.append(Prediction(t, y))
    return out
