"""A small synthetic benchmark in the trial format, for tests and development only.

The label is history dependent on purpose: a relaxing spring (the Deng et al. template
F = k·x + Σ aᵢ·zᵢ with żᵢ = ẋ − zᵢ/τᵢ) pressed by a random depth profile, so a model
needs memory to fit it. It is *not* the physics simulator; it only has its file layout.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from physics.dataset import TrialEntry, file_digest, write_manifest
from physics.trial import ADC_PER_NEWTON, BASELINE, COLUMNS, SAMPLE_RATE_HZ, Trial, write_trial


def synthetic_trial(seed: int, n: int, surface: str = "wood", tool: str = "standard"
                    ) -> Trial:
    """Return one synthetic trial of ``n`` samples with a relaxing-spring FSR label."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / SAMPLE_RATE_HZ
    t = np.arange(n) * dt
    # Piecewise-smooth press depth (mm): random targets held for random durations.
    knots = np.sort(rng.uniform(0, t[-1], size=max(3, n // 150)))
    depth = np.interp(t, knots, rng.uniform(0.0, 3.0, size=knots.size))
    depth = np.convolve(depth, np.ones(15) / 15, mode="same")
    depth[: n // 10] = 0.0
    vel = np.gradient(depth, dt)
    stiff = {"wood": 1.0, "steel": 1.3, "composite": 0.7}.get(surface, 1.0)
    taus, gains = (0.2, 1.5), (0.6, 0.4)
    z = np.zeros((n, 2))
    for i in range(1, n):
        for j, tau in enumerate(taus):
            z[i, j] = z[i - 1, j] + dt * (vel[i] - z[i - 1, j] / tau)
    force = np.clip(stiff * (0.8 * depth + z @ np.asarray(gains)), 0.0, None)  # N
    phase = rng.uniform(0, 2 * np.pi, size=6)
    q = 0.3 * np.sin(0.4 * t[:, None] + phase) + np.linspace(-1, 1, 6)
    dq = np.gradient(q, dt, axis=0)
    tau_j = 5 * np.cos(q) + 0.2 * force[:, None] + rng.normal(0, 0.2, (n, 6))
    wrench = np.column_stack([
        0.3 * force, 0.1 * force, -0.9 * force, 0.02 * force, -0.01 * force, 0.0 * force,
    ]) + rng.normal(0, 0.05, (n, 6))
    wrench[:, :3] = np.round(wrench[:, :3] / 0.5) * 0.5  # the sensor's 0.5 N resolution
    fsr = np.round(ADC_PER_NEWTON * force + rng.normal(0, 3, n))
    data = np.column_stack([t, q, dq, tau_j, wrench, fsr])
    frame = pd.DataFrame(data, columns=list(COLUMNS))
    frame["gt_fn"] = force
    meta = {"surface": surface, "tool": tool, "seed": seed, "synthetic": True,
            "calibration": {"coeffs": [0, 0, 0, 0, 1 / ADC_PER_NEWTON, 0.0]}}
    return Trial(frame=frame, meta=meta)


def write_synthetic_benchmark(root: str | Path, *, n_train: int = 8, n_val: int = 3,
                              n_samples: int = 900, seed: int = 0) -> Path:
    """Write a baseline-regime benchmark (train + val) with a manifest; return its root."""
    root = Path(root)
    surface, tool = BASELINE
    entries = []
    for k in range(n_train + n_val):
        split = "train" if k < n_train else "val"
        rel = f"{surface}__{tool}/trial_{k:04d}.parquet"
        path = write_trial(synthetic_trial(seed * 10_000 + k, n_samples, surface, tool),
                           root / rel)
        entries.append(TrialEntry(rel, surface, tool, split, seed * 10_000 + k,
                                  file_digest(path)))
    write_manifest(root, entries, {"synthetic": True, "simulator_version": "synthetic"})
    return root
