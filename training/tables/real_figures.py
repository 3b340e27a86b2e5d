"""Figures of the real-data tables: a held-out trial under each estimator, error against K."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from training.metrics import TrialPrediction

NOTE = "real recordings"


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trial_figure(by_name: Mapping[str, Sequence[TrialPrediction]], splits: Any, path: Path, *,
                 unit: str) -> Path:
    """Plot the held-out trial of median LSTM error: its label and every estimate over time."""
    plt = _plt()
    names = list(by_name)
    ref = next((n for n in names if n.startswith("LSTM")), names[0])
    errs = [float(np.sqrt(np.mean((p.p_adc - p.y_adc) ** 2))) for p in by_name[ref]]
    pick = int(np.argsort(errs)[len(errs) // 2])
    rate = float(splits.schema.sample_rate_hz)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True,
                                      constrained_layout=True,
                                      gridspec_kw={"height_ratios": [2, 1]})
    first = by_name[ref][pick]
    t = first.t / rate
    top.plot(t, first.y_adc, color="k", lw=2, label=f"{splits.schema.label.name} (label)")
    for name in names:
        p = by_name[name][pick]
        rmse = float(np.sqrt(np.mean((p.p_adc - p.y_adc) ** 2)))
        (line,) = top.plot(p.t / rate, p.p_adc, lw=1, label=f"{name}: {rmse:.2f} {unit}")
        bottom.plot(p.t / rate, p.p_adc - p.y_adc, lw=0.8, color=line.get_color())
    top.set_ylabel(f"{splits.schema.label.name}, {unit}")
    top.set_title(f"held-out trial {first.name} ({NOTE})", fontsize=9)
    top.legend(fontsize=7, ncol=2)
    bottom.axhline(0, color="k", lw=0.5)
    bottom.set_ylabel(f"error, {unit}")
    bottom.set_xlabel("time, s")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def k_figure(curves: Mapping[str, Mapping[int, float]], base: float, path: Path, *,
             unit: str) -> Path:
    """Plot mean RMSE over the shifted conditions against the support size K, per method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
    for name, by_k in curves.items():
        ks = sorted(by_k)
        ax.plot(ks, [by_k[k] for k in ks], marker="o", label=name)
    ax.axhline(base, color="k", lw=0.8, ls="--", label="base condition (held out)")
    ax.axhline(2 * base, color="k", lw=0.6, ls=":", label="2 × base")
    ax.set_xlabel("support trials K")
    ax.set_ylabel(f"mean RMSE over conditions, {unit}")
    ax.set_title(f"few-shot adaptation ({NOTE})", fontsize=9)
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def condition_figure(rows: Mapping[str, Mapping[str, float]], base: float, path: Path, *,
                     unit: str) -> Path:
    """Bar chart: RMSE per shifted condition under each method (K = the table's K)."""
    plt = _plt()
    conds = list(rows)
    methods = list(next(iter(rows.values()))) if rows else []
    fig, ax = plt.subplots(figsize=(9, 3.8), constrained_layout=True)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(conds))
    for i, m in enumerate(methods):
        ax.bar(x + (i - (len(methods) - 1) / 2) * width, [rows[c][m] for c in conds], width,
               label=m)
    ax.axhline(base, color="k", lw=0.8, ls="--", label="base condition")
    ax.set_xticks(x, conds, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(f"RMSE, {unit}")
    ax.set_title(f"held-out trials of each shifted condition ({NOTE})", fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
