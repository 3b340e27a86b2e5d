"""Shared fixtures: a tiny synthetic benchmark in the trial format (built once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest

from training.synthetic import write_synthetic_benchmark


@pytest.fixture(scope="session")
def tiny_bench(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return the root of an 8-train / 3-val synthetic benchmark of 900-sample trials."""
    return write_synthetic_benchmark(tmp_path_factory.mktemp("bench"), n_train=8, n_val=3,
                                     n_samples=900)
