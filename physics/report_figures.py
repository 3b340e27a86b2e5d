"""Figures of the simulator report (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from physics.report_metrics import PressLoop, RegimeMetrics, _wrist_force_in_s
from physics.trial import SURFACES, TOOLS, Trial, regime_name


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def loops_figure(by_regime: dict[str, list[Trial]], path: Path) -> Path:
    """Force–indentation loops of one trial per regime (3 × 3 grid)."""
    plt = _plt()
    fig, axes = plt.subplots(3, 3, figsize=(11, 9), sharex=False)
    for i, surface in enumerate(SURFACES):
        for j, tool in enumerate(TOOLS):
            ax = axes[i, j]
            trials = by_regime.get(regime_name(surface, tool), [])
            if trials:
                f = trials[0].frame
                ax.plot(1e3 * f["gt_penetration"], f["gt_fn"], lw=0.6)
            ax.set_title(f"{surface} × {tool}", fontsize=9)
            ax.set_xlabel("commanded depth [mm]", fontsize=8)
            ax.set_ylabel("true tip normal force [N]", fontsize=8)
    fig.suptitle("Force–depth over a whole trial (simulated): one trial per regime")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def press_loops_figure(loops: dict[str, PressLoop], path: Path) -> Path:
    """Controlled press-release loops, one panel per surface, the three tools overlaid."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, surface in zip(axes, SURFACES, strict=True):
        for tool in TOOLS:
            loop = loops.get(regime_name(surface, tool))
            if loop is not None:
                ax.plot(1e3 * loop.depth, loop.force, lw=0.9,
                        label=f"{tool} (loss {loop.loss:.0%})")
        ax.set_title(surface, fontsize=10)
        ax.set_xlabel("commanded depth [mm]")
        ax.set_ylabel("true tip normal force [N]")
        ax.legend(fontsize=8)
    fig.suptitle("Force–indentation loops (simulated): press to 3 N in 2 s, release in 2 s")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def metrics_figure(metrics: dict[str, RegimeMetrics], path: Path) -> Path:
    """Bar charts of the regime metrics."""
    plt = _plt()
    names = list(metrics)
    fields = (("impact_spike", "impact spike above running median [N]"),
              ("impact_rate", "peak dF/dt at impact [N/s]"), ("wrist_r2", "R² tip Fn ~ wrist Fz"),
              ("moment_per_newton", "|m_xy| / Fn sliding [N·m/N]"))
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    for ax, (key, label) in zip(axes.ravel(), fields, strict=True):
        ax.bar(range(len(names)), [getattr(metrics[n], key) for n in names])
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=7)
        ax.set_title(label, fontsize=9)
    fig.suptitle("Regime differences (simulated)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def wrist_figure(by_regime: dict[str, list[Trial]], path: Path) -> Path:
    """True tip normal force against the (tared, negated) wrist normal force, per regime."""
    plt = _plt()
    fig, axes = plt.subplots(3, 3, figsize=(12, 9))
    for i, surface in enumerate(SURFACES):
        for j, tool in enumerate(TOOLS):
            ax = axes[i, j]
            trials = by_regime.get(regime_name(surface, tool), [])
            if trials:
                f = trials[0].frame
                fz = _wrist_force_in_s(trials[0])[:, 2]
                off = np.median(fz[f["gt_fn"].to_numpy() <= 0.0])
                ax.plot(f["t"], f["gt_fn"], lw=0.7, label="tip Fn (true)")
                ax.plot(f["t"], fz - off, lw=0.7, label="wrist Fz in S (tared)")
            ax.set_title(f"{surface} × {tool}", fontsize=9)
            ax.legend(fontsize=6)
    fig.suptitle("Wrist force is not tip force (simulated)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
