"""Builders for the service tests: a tiny trained backbone and synthetic trials.

The trials come from training/synthetic.py (a relaxing-spring label, *not* the physics
simulator), so the tests stay fast; the regime used for adaptation is composite, whose
stiffness differs most from the baseline's.
"""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

from physics.trial import Trial, write_trial
from training.synthetic import synthetic_trial

N_SAMPLES = 600
WINDOW_T = 64
SURFACE, TOOL = "composite", "soft"


def export_tiny_backbone(out: Path) -> Path:
    """Pretrain a FiLM LSTM for a few epochs on a synthetic baseline and export it."""
    from training.data import load_splits
    from training.export import export_artifacts
    from training.film_train import film_recipe, pretrain_film
    from training.synthetic import write_synthetic_benchmark

    with tempfile.TemporaryDirectory() as tmp:
        splits = load_splits(write_synthetic_benchmark(tmp, n_train=6, n_val=2,
                                                       n_samples=900))
    model, _ = pretrain_film(splits, film_recipe(
        formulation="tbptt", max_epochs=4, seg_len=900, chunk=300, burn_in=100, stream_batch=6,
        threads=1))
    export_artifacts(model, splits.norm, out, window=WINDOW_T,
                     source={"arch": "lstm_film", "data_digest": splits.digest})
    return out


def trial(seed: int, surface: str = SURFACE, tool: str = TOOL, n: int = N_SAMPLES) -> Trial:
    """Return a synthetic (not simulated) trial of a regime."""
    return synthetic_trial(seed, n, surface, tool)


def trial_bytes(t: Trial, fmt: str = "parquet") -> bytes:
    """Return a trial file's bytes (Parquet, or CSV without its sidecar)."""
    if fmt == "csv":
        buf = io.StringIO()
        t.frame.to_csv(buf, index=False, float_format="%.9g", lineterminator="\n")
        return buf.getvalue().encode()
    with tempfile.TemporaryDirectory() as tmp:
        return write_trial(t, Path(tmp) / "trial.parquet").read_bytes()
