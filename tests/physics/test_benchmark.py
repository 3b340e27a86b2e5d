"""The benchmark writer: split sizes, seeds, manifest, determinism, the process pool."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from physics.benchmark import benchmark_jobs, regime_jobs, write_jobs
from physics.dataset import Dataset
from physics.trial import BASELINE, read_trial

SHORT = {"motion.duration": 6.0}


def test_benchmark_has_the_issue_split_sizes() -> None:
    jobs = benchmark_jobs(oracle=20)
    base = [j for j in jobs if (j.surface, j.tool) == BASELINE]
    assert sum(j.split == "train" for j in base) == 56
    assert sum(j.split == "val" for j in base) == 14
    shifted = [j for j in jobs if (j.surface, j.tool) != BASELINE]
    assert len({(j.surface, j.tool) for j in shifted}) == 8
    for split, count in (("support", 5), ("test", 14), ("oracle", 20)):
        assert sum(j.split == split for j in shifted) == 8 * count
    assert len({j.seed for j in jobs}) == len(jobs)
    assert len({j.file for j in jobs}) == len(jobs)
    assert not any(j.split == "oracle" for j in benchmark_jobs())


def _tiny(seed: int = 0) -> list:
    jobs = regime_jobs("wood", "standard", (("train", 1), ("val", 1)), seed=seed,
                       fmt="parquet", overrides=SHORT)
    return jobs + regime_jobs("steel", "soft", (("support", 1),), seed=seed, fmt="parquet",
                              overrides=SHORT)


def test_written_dataset_opens_through_its_manifest(tmp_path: Path) -> None:
    write_jobs(tmp_path / "a", _tiny(), info={"seed": 0}, workers=1, progress=False)
    write_jobs(tmp_path / "b", _tiny(), info={"seed": 0}, workers=1, progress=False)
    a, b = Dataset(tmp_path / "a"), Dataset(tmp_path / "b")
    assert a.digest == b.digest  # same seed, same bytes, same manifest
    assert a.doc["kind"] == "simulated"
    val = a.select(surface="wood", tool="standard", split="val")
    assert [e.file for e in val] == ["wood__standard/trial_0001.parquet"]
    trial = read_trial(tmp_path / "a" / val[0].file)
    assert trial.meta["split"] == "val"
    assert a.regimes() == ["steel__soft", "wood__standard"]


@pytest.mark.slow
def test_process_pool_gives_the_same_files(tmp_path: Path) -> None:
    jobs = _tiny(seed=3)[:2]
    write_jobs(tmp_path / "serial", jobs, info={}, workers=1, progress=False)
    write_jobs(tmp_path / "pool", jobs, info={}, workers=2, progress=False)
    assert Dataset(tmp_path / "serial").digest == Dataset(tmp_path / "pool").digest


def test_trials_carry_their_regime_calibration(tmp_path: Path) -> None:
    from physics.benchmark import calibrations
    from training.metrics import to_newton

    cal = calibrations([("wood", "standard")], overrides=SHORT)
    write_jobs(tmp_path, _tiny()[:1], info={"calibration": cal}, workers=1, progress=False)
    ds = Dataset(tmp_path)
    (trial,) = ds.load(ds.select(split="train"))
    coeffs = trial.meta["calibration"]["coeffs"]
    assert len(coeffs) == 6  # 5th order, fitted on the bench (paper: < 0.08 N)
    assert cal["wood__standard"]["rmse_n"] < 0.08
    newton, how = to_newton(np.array([0.0, 120.0, 600.0]), trial.meta)
    assert how == "calibration polynomial"
    assert newton[0] < 0.1 < newton[1] < newton[2] < 6.0  # monotone over the used range
