"""Builders for the FiLM / adaptation / export tests: tiny models and synthetic trials."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from physics.dataset import TrialEntry, file_digest, write_manifest
from physics.trial import FEATURES, Trial, regime_name, write_trial

FZ = FEATURES.index("fz")
N_SAMPLES = 240


def synthetic_trial(seed: int, *, gain: float = 1.0, offset: float = 0.0, tau: float = 8.0,
                    n: int = N_SAMPLES, surface: str = "wood", tool: str = "standard") -> Trial:
    """Return a trial whose FSR label is a lagged, regime-scaled function of the F/T force."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 300.0
    freqs = rng.uniform(0.5, 3.0, size=24)
    phases = rng.uniform(0, 2 * np.pi, size=24)
    x = np.sin(2 * np.pi * freqs * t[:, None] + phases) + 0.05 * rng.normal(size=(n, 24))
    press = np.clip(np.sin(np.pi * t / t[-1]) * rng.uniform(1.0, 3.0), 0, None)
    x[:, FZ] = -press * 4.0 + 0.05 * rng.normal(size=n)
    lag = np.zeros(n)
    for i in range(1, n):  # first-order lag: a history dependence the LSTM must carry
        lag[i] = lag[i - 1] + (press[i] - lag[i - 1]) / tau
    fsr = np.round(gain * 120.0 * lag + offset + rng.normal(scale=2.0, size=n))
    frame = pd.DataFrame(x.astype(np.float64), columns=list(FEATURES))
    frame.insert(0, "t", t)
    frame["fsr"] = fsr
    return Trial(frame=frame, meta={"surface": surface, "tool": tool, "seed": seed})


#: Synthetic regimes: label gain, offset and lag per (surface, tool).
REGIMES: dict[tuple[str, str], tuple[float, float, float]] = {
    ("wood", "standard"): (1.0, 0.0, 8.0),
    ("steel", "hard"): (1.5, 25.0, 4.0),
    ("composite", "soft"): (0.7, -10.0, 16.0),
}


def write_synthetic_dataset(root: Path, *, n_train: int = 6, n_val: int = 2, n_support: int = 3,
                            n_test: int = 2, n_oracle: int = 0) -> Path:
    """Write a small benchmark in the real layout (trial files + manifest.json)."""
    entries: list[TrialEntry] = []
    seed = 0
    for (surface, tool), (gain, offset, tau) in REGIMES.items():
        base = (surface, tool) == ("wood", "standard")
        splits = ({"train": n_train, "val": n_val} if base
                  else {"support": n_support, "test": n_test, "oracle": n_oracle})
        for split, count in splits.items():
            for _ in range(count):
                rel = f"{regime_name(surface, tool)}/trial_{seed:04d}.parquet"
                trial = synthetic_trial(seed, gain=gain, offset=offset, tau=tau,
                                        surface=surface, tool=tool)
                path = write_trial(trial, root / rel)
                entries.append(TrialEntry(rel, surface, tool, split, seed, file_digest(path)))
                seed += 1
    write_manifest(root, entries, {"generator": "tests/training/film_fixtures.py (synthetic)"})
    return root


def random_film_model(seed: int = 0, d_z: int = 8):  # type: ignore[no-untyped-def]
    """Return a randomly initialised FiLMModel on the contracts' LSTM."""
    import torch

    from training.film import FiLMConfig, FiLMModel
    from training.models.lstm import LSTMModel

    torch.manual_seed(seed)
    return FiLMModel(LSTMModel(), FiLMConfig(d_z=d_z)).eval()


def random_norm(seed: int = 0):  # type: ignore[no-untyped-def]
    """Return a Normalisation with non-trivial statistics (so folding it in is tested)."""
    from training.data import Normalisation

    rng = np.random.default_rng(seed)
    return Normalisation(rng.normal(size=24).astype(np.float32),
                         rng.uniform(0.5, 2.0, size=24).astype(np.float32), 150.0, 60.0)
