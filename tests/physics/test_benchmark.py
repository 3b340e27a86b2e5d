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


def _two_trials(protocol: str) -> list:
    return regime_jobs("wood", "standard", (("train", 2),), seed=0, fmt="parquet",
                       overrides=SHORT, protocol=protocol)


def _plans(protocol: str) -> list:
    from physics.simulate import simulate_parts

    return [simulate_parts(j.surface, j.tool, seed=j.seed, overrides=j.overrides,
                           plan_seed=j.plan_seed, tare_seconds=j.tare_seconds)
            for j in _two_trials(protocol)]


def test_paper_protocol_repeats_the_motion_plan_and_varied_does_not() -> None:
    a, b = _plans("paper")
    assert np.array_equal(a.plan.flange_position, b.plan.flange_position)
    assert np.array_equal(a.plan.target_force, b.plan.target_force)
    # ... while the materials and the sensors still vary from trial to trial
    assert a.params["sponge.k1"] != b.params["sponge.k1"]
    assert not np.array_equal(a.trial.frame["fsr"], b.trial.frame["fsr"])
    c, d = _plans("varied")
    assert c.plan.flange_position.shape != d.plan.flange_position.shape or not np.allclose(
        c.plan.flange_position, d.plan.flange_position)
    assert c.params["motion.target_force"] != d.params["motion.target_force"]


def test_paper_protocol_tares_the_wrist_ft_and_varied_does_not() -> None:
    from physics.trial import WRENCH

    (paper, _), (varied, _) = _plans("paper"), _plans("varied")
    start = paper.trial.frame.loc[:29, list(WRENCH)].to_numpy()
    assert np.abs(start.mean(axis=0)).max() < 1e-9  # zeroed on the first 0.1 s
    idle = paper.trial.frame.loc[:119, ["fx", "fy", "fz"]].to_numpy()  # 0.4 s at rest
    assert np.abs(idle.mean(axis=0)).max() < 0.3  # noise quantised at 0.5 N remains
    raw = varied.trial.frame.loc[:29, ["fx", "fy", "fz"]].to_numpy()
    assert np.abs(raw.mean(axis=0)).max() > 0.3  # the tool's weight and the zero drift
    assert paper.trial.meta["ft_tare_seconds"] == 0.1


def test_protocols_come_from_the_committed_file() -> None:
    from physics.benchmark import load_protocol, protocol_names

    assert {"paper", "varied"} <= set(protocol_names())
    paper = load_protocol("paper")
    assert paper.plan == "shared"
    assert paper.tare_seconds > 0
    assert paper.plan_seed(0) == paper.plan_seed(0) != paper.plan_seed(1)
    assert load_protocol("varied").plan_seed(0) is None
    assert len(str(paper.record()["file_sha256"])) == 64
    with pytest.raises(ValueError, match="unknown protocol 'paperr'"):
        load_protocol("paperr")


def test_benchmark_jobs_default_to_the_paper_protocol() -> None:
    jobs = benchmark_jobs()
    assert {j.protocol for j in jobs} == {"paper"}
    assert len({j.plan_seed for j in jobs}) == 1
    assert {j.plan_seed for j in benchmark_jobs(protocol="varied")} == {None}


def test_cli_rejects_an_unknown_protocol(tmp_path: Path) -> None:
    import typer
    from typer.testing import CliRunner

    from physics.cli import register

    app = typer.Typer()
    register(app)
    res = CliRunner().invoke(app, ["simulate", "--out", str(tmp_path / "d"), "--protocol",
                                   "paperr"])
    assert res.exit_code == 2
    assert "unknown protocol 'paperr'" in res.output
    assert not (tmp_path / "d").exists()
