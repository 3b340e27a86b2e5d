"""Figures of the reproduction: residual histogram, force profiles over normalised time."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from training.metrics import TrialPrediction

BINS = 50


def binned(tp: TrialPrediction, values: np.ndarray, bins: int = BINS) -> np.ndarray:
    """Average ``values`` (one per evaluated sample) into bins of normalised trial time."""
    k = np.minimum((tp.t / max(tp.n, 1) * bins).astype(int), bins - 1)
    sums = np.bincount(k, weights=values, minlength=bins)
    counts = np.bincount(k, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return sums / counts


def profiles(preds: Sequence[TrialPrediction]) -> dict[str, np.ndarray]:
    """Return mean/std over trials of true and predicted force and MAE, per time bin."""
    true = np.array([binned(tp, tp.y_adc) for tp in preds])
    pred = np.array([binned(tp, tp.p_adc) for tp in preds])
    err = np.array([binned(tp, np.abs(tp.p_adc - tp.y_adc)) for tp in preds])
    return {"true_mean": np.nanmean(true, 0), "true_std": np.nanstd(true, 0),
            "pred_mean": np.nanmean(pred, 0), "pred_std": np.nanstd(pred, 0),
            "mae": np.nanmean(err, 0)}


def residual_histogram(preds: Sequence[TrialPrediction], path: Path, label: str) -> Path:
    """Plot the histogram of residuals (prediction − label, ADC) with their mean."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = np.concatenate([tp.p_adc - tp.y_adc for tp in preds])
    fig, ax = plt.subplots(figsize=(5, 3.2), constrained_layout=True)
    lim = float(np.percentile(np.abs(res), 99.5)) or 1.0
    ax.hist(res, bins=80, range=(-lim, lim), color="tab:blue", alpha=0.8)
    ax.axvline(float(res.mean()), color="k", lw=1)
    ax.set_xlabel("residual (prediction − FSR), ADC")
    ax.set_ylabel("samples")
    ax.set_title(f"{label}: μ = {res.mean():.2f}, σ = {res.std():.2f} ADC (simulated data)",
                 fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def profile_figure(by_arch: Mapping[str, Sequence[TrialPrediction]], path: Path) -> Path:
    """Plot mean ± 1 std force over normalised time per architecture, and MAE per bin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = (np.arange(BINS) + 0.5) / BINS * 100
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True,
                                      constrained_layout=True,
                                      gridspec_kw={"height_ratios": [2, 1]})
    first = True
    for name, preds in by_arch.items():
        prof = profiles(preds)
        if first:
            top.plot(x, prof["true_mean"], color="k", lw=2, label="FSR (label)")
            top.fill_between(x, prof["true_mean"] - prof["true_std"],
                             prof["true_mean"] + prof["true_std"], color="k", alpha=0.1)
            first = False
        (line,) = top.plot(x, prof["pred_mean"], lw=1.2, label=name)
        top.fill_between(x, prof["pred_mean"] - prof["pred_std"],
                         prof["pred_mean"] + prof["pred_std"], color=line.get_color(),
                         alpha=0.12)
        bottom.plot(x, prof["mae"], color=line.get_color(), lw=1.2, label=name)
    top.set_ylabel("force, ADC")
    top.set_title("Validation trials (simulated): mean ± 1 std over trials", fontsize=9)
    top.legend(fontsize=7, ncol=2)
    bottom.set_ylabel("MAE, ADC")
    bottom.set_xlabel("normalised trial time, %")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def curve_figure(xs: Sequence[float], series: Mapping[str, Sequence[float]], path: Path, *,
                 xlabel: str, ylabel: str, title: str, logx: bool = False) -> Path:
    """Plot one or more y-series against xs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2), constrained_layout=True)
    for name, ys in series.items():
        ax.plot(xs, ys, marker="o", label=name)
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
