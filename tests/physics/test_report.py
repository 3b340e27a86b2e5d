"""The simulator report: its numbers on tiny data and the checks they stand for."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from physics.benchmark import regime_jobs, write_jobs
from physics.report import write_report
from physics.report_metrics import history_rmse, ranges
from physics.trial import COLUMNS, FEATURES, SURFACES, TOOLS, Trial

SHORT = {"motion.duration": 6.0}


def _synthetic(seed: int, lagged: bool) -> Trial:
    """A trial whose label is one smooth input 0.3 s ago (or now)."""
    rng = np.random.default_rng(seed)
    n = 1500
    frame = pd.DataFrame(rng.normal(size=(n, len(COLUMNS))), columns=list(COLUMNS))
    x = np.convolve(rng.normal(size=n + 200), np.ones(30) / np.sqrt(30), mode="same")[200:]
    frame[FEATURES[18]] = x
    frame["fsr"] = 100 * np.r_[np.zeros(90), x[:-90]] if lagged else 100 * x
    frame["gt_fn"] = np.abs(frame["fsr"]) / 120
    return Trial(frame=frame, meta={})


def test_history_rmse_sees_history_only_where_there_is_some() -> None:
    lagged = [_synthetic(s, True) for s in range(4)]
    current, window = history_rmse(lagged[:3], lagged[3:])
    assert window < 0.5 * current
    memoryless = [_synthetic(s, False) for s in range(4)]
    current, window = history_rmse(memoryless[:3], memoryless[3:])
    assert current < 1.0
    assert window < 1.0


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("bench")
    jobs = regime_jobs("wood", "standard", (("train", 3), ("val", 1)), seed=0, fmt="parquet",
                       overrides=SHORT)
    for s in SURFACES:
        for t in TOOLS:
            if (s, t) != ("wood", "standard"):
                jobs += regime_jobs(s, t, (("test", 1),), seed=0, fmt="parquet", overrides=SHORT)
    write_jobs(root, jobs, info={}, workers=1, progress=False)
    return root


def test_simulated_channels_are_in_range(tiny_dataset: Path) -> None:
    from physics.dataset import Dataset

    ds = Dataset(tiny_dataset)
    rg = ranges(ds.load(ds.entries))
    assert rg.fsr_min >= 0.0
    assert 200.0 < rg.fsr_max_calibrated < 720.0  # 1 N ≈ 120 ADC over 0-5 N
    assert (rg.torque_ratio < 1.0).all()
    assert (rg.speed_ratio < 1.0).all()


def test_report_writes_markdown_and_figures(tiny_dataset: Path, tmp_path: Path) -> None:
    path = write_report(dataset=tiny_dataset, out_dir=tmp_path, small=True)
    text = path.read_text()
    for heading in ("## Ranges", "## History matters", "## The regimes differ",
                    "## FSR calibration", "which are estimates"):
        assert heading in text
    assert "simulated" in text
    assert text.count("| wood__standard |") == 1
    for png in ("loops.png", "trial_loops.png", "regimes.png", "wrist_vs_tip.png",
                "example_trial.png"):
        assert (tmp_path / png).stat().st_size > 1000
