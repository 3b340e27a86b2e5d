"""PNG of one trial: joints, torques, wrist wrench, FSR with the true tip force, phases."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physics.interfaces import PHASES
from physics.trial import (
    ADC_PER_NEWTON,
    JOINT_POSITIONS,
    JOINT_TORQUES,
    JOINT_VELOCITIES,
    LABEL,
    WRENCH,
    Trial,
)


def plot_trial(trial: Trial, path: str | Path) -> Path:
    """Write a six-panel PNG of the trial and return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = trial.frame
    t = f["t"].to_numpy()
    fig, axes = plt.subplots(6, 1, figsize=(11, 13), sharex=True)
    panels = (
        (JOINT_POSITIONS, "joint angle [rad]"),
        (JOINT_VELOCITIES, "joint speed [rad/s]"),
        (JOINT_TORQUES, "commanded torque [N·m]"),
    )
    for ax, (cols, label) in zip(axes[:3], panels, strict=True):
        for c in cols:
            ax.plot(t, f[c], lw=0.8, label=c)
        ax.set_ylabel(label)
        ax.legend(ncol=6, fontsize=7, loc="upper right")
    ax = axes[3]
    for c in WRENCH[:3]:
        ax.plot(t, f[c], lw=0.8, label=c)
    ax.set_ylabel("wrist force [N]")
    twin = ax.twinx()
    for c in WRENCH[3:]:
        twin.plot(t, f[c], lw=0.6, ls="--", label=c)
    twin.set_ylabel("wrist moment [N·m]")
    ax.legend(ncol=3, fontsize=7, loc="upper left")
    twin.legend(ncol=3, fontsize=7, loc="upper right")
    ax = axes[4]
    if LABEL in f.columns and f[LABEL].notna().any():
        ax.plot(t, f[LABEL], lw=0.8, label="FSR [ADC]")
    if "gt_fn" in f.columns:
        ax.plot(t, f["gt_fn"] * ADC_PER_NEWTON, lw=0.8, label=f"true Fn × {ADC_PER_NEWTON:.0f}")
    ax.set_ylabel("ADC counts")
    ax.legend(fontsize=7, loc="upper right")
    ax = axes[5]
    if "gt_phase" in f.columns:
        ax.step(t, f["gt_phase"], where="post", lw=0.8)
    ax.set_yticks(np.arange(len(PHASES)), PHASES, fontsize=7)
    ax.set_xlabel("t [s]")
    kind = trial.meta.get("kind", "trial")
    fig.suptitle(f"{kind}: {trial.surface} × {trial.tool}  {trial.meta.get('trial_id', '')}")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
