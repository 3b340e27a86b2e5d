"""Figures of a diagnosis: where the residual sits, the fit before/after, and the evidence."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physics.discrepancy.diagnose import Diagnosis
from physics.discrepancy.library import EFFECTS
from physics.discrepancy.signals import F64


def _binned(x: F64, y: F64, bins: int = 40) -> tuple[F64, F64]:
    edges = np.quantile(x, np.linspace(0, 1, bins + 1))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    counts = np.maximum(np.bincount(idx, minlength=bins), 1)
    return (np.bincount(idx, x, bins) / counts, np.bincount(idx, y, bins) / counts)


def _evidence_axes(d: Diagnosis) -> tuple[str, F64, str, bool]:
    """Return the evidence plot's x-axis for the top effect: label, values, title, by branch."""
    effect = EFFECTS.get(d.findings[0].effect)
    axes = effect.figure(d) if effect is not None else None
    if axes is not None:
        return axes
    return ("nominal prediction", d.selection.nominal.prediction,
            "residual against prediction", False)


def write_figures(d: Diagnosis, out_dir: Path) -> list[Path]:
    """Write residual.png, fit.png, evidence.png and whiteness.png; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    prob = d.prob
    r0 = prob.y - d.selection.nominal.prediction
    r1 = prob.y - d.final.prediction
    paths = []

    slices = prob.file_slices()[:3]
    fig, axes = plt.subplots(len(slices), 1, figsize=(10, 2.6 * len(slices)), squeeze=False)
    for ax, (f, sl) in zip(axes[:, 0], enumerate(slices), strict=False):
        ax.plot(prob.t[sl], r0[sl], lw=0.5, color="C3", label="residual, nominal")
        for s in d.segments:
            if s.file == prob.files[f]:
                ax.axvspan(s.t_start, s.t_end, color="C1", alpha=0.25)
        ax.set_title(f"{prob.files[f]}: residual of {prob.measured}; shaded = located segments",
                     fontsize=9)
        ax.set_xlabel("t, s")
    fig.tight_layout()
    paths.append(out_dir / "residual.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    sl = slices[0]
    # The held-out block of the first file with the most nominal residual energy.
    blocks_here = [b for b in prob.holdout_blocks if np.any(prob.block[sl] == b)]
    energy = [float(np.sum(r0[sl][prob.block[sl] == b] ** 2)) for b in blocks_here]
    chosen = blocks_here[int(np.argmax(energy))] if blocks_here else prob.block[sl][0]
    block = np.flatnonzero(prob.block[sl] == chosen)
    fig, ax = plt.subplots(2, 1, figsize=(10, 5.5))
    t = prob.t[sl]
    ax[0].plot(t[block], prob.y[sl][block], "k.", ms=1.5, label="measured")
    ax[0].plot(t[block], d.selection.nominal.prediction[sl][block], color="C3", lw=1,
               label=f"nominal (RMSE {d.holdout_before:.3g})")
    ax[0].plot(t[block], d.final.prediction[sl][block], color="C2", lw=1,
               label=f"with {', '.join(x.effect for x in d.findings)} "
                     f"(RMSE {d.holdout_after:.3g})")
    ax[0].legend(fontsize=8)
    ax[0].set_title("held-out samples: before and after", fontsize=9)
    ax[1].plot(t[block], r0[sl][block], color="C3", lw=0.7, label="residual before")
    ax[1].plot(t[block], r1[sl][block], color="C2", lw=0.7, label="residual after")
    ax[1].legend(fontsize=8)
    ax[1].set_xlabel("t, s")
    fig.tight_layout()
    paths.append(out_dir / "fit.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    label, xv, title, by_branch = _evidence_axes(d)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    step = max(prob.n // 8000, 1)
    ax.scatter(xv[::step], r0[::step], s=2, c=np.sign(prob.v[::step]), cmap="coolwarm",
               alpha=0.5)
    if by_branch:
        # Loading and unloading branches apart: a loop is hysteresis, one curve is stiffness.
        for sel, colour, name in ((prob.v > 0, "C3", "mean, v > 0"),
                                  (prob.v < 0, "C0", "mean, v < 0")):
            if np.count_nonzero(sel) > 100:
                bx, by = _binned(xv[sel], r0[sel], 25)
                ax.plot(bx, by, "-", color=colour, lw=2, label=name)
    else:
        bx, by = _binned(xv, r0)
        ax.plot(bx, by, "k-", lw=1.5, label="binned mean")
    lo, hi = np.percentile(r0, [0.5, 99.5])
    pad = 0.2 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlabel(label)
    ax.set_ylabel(f"residual of {prob.measured}, nominal")
    ax.set_title(f"{d.findings[0].effect}: {title}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out_dir / "evidence.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    h = prob.holdout_mask
    for r, name, c in ((r0[h], "before", "C3"), (r1[h], "after", "C2")):
        rr = r - r.mean()
        den = float(rr @ rr) or 1.0
        lags = np.arange(1, 101)
        ax.plot(lags, [float(rr[:-k] @ rr[k:]) / den for k in lags], color=c, label=name)
    band = 2.58 / np.sqrt(int(h.sum()))
    ax.axhspan(-band, band, color="0.8")
    ax.set_xlabel("lag, samples")
    ax.set_ylabel("autocorrelation")
    ax.set_title("residual whiteness on held-out blocks (grey: 99 % band)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out_dir / "whiteness.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
