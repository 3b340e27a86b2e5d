"""`tipforce calibrate` on "real" recordings it never made (simulated data, tests/calibration).

Small and fast: 4-second trials, a tiny synthetic backbone and seconds of training. The
measured figures (full-length trials, the demo's backbone, K = 5) are bench/calibrate_suite.py's
and docs/results/calibrate/.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from app.cli import build
from physics.discrepancy.calibrate import calibrate_simulator
from signals.trial import read_trial
from tests.calibration.recordings import TRUTH, write_recordings

DURATION = 4.0


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("recordings")
    return {c: write_recordings(root / c, c, n=6, duration=DURATION)[0].parent
            for c in ("none", "stiffness")}


@pytest.fixture(scope="module")
def backbone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from tests.app.builders import export_tiny_backbone

    return export_tiny_backbone(tmp_path_factory.mktemp("backbone"))


def _read(folder: Path) -> list:
    return [read_trial(p) for p in sorted(folder.glob("*.csv"))]


def test_recordings_carry_no_answer(recordings: dict[str, Path]) -> None:
    """The generator writes what a lab records: no parameters, switches or seeds."""
    for folder in recordings.values():
        meta = json.loads(next(folder.glob("*.json")).read_text())
        assert set(meta) <= {"kind", "surface", "tool", "trial_id", "sample_rate_hz",
                             "ft_tare_seconds"}
        frame = read_trial(next(folder.glob("*.csv"))).frame
        assert not [c for c in frame.columns if c.startswith("gt_")]


def test_a_softer_sponge_is_found_and_nothing_on_the_nominal(recordings: dict[str, Path]
                                                             ) -> None:
    """A 40 % softer sponge comes out below the literature range; the nominal's does not.

    Four short trials are a small sample of the per-trial stiffness draws (uniform over
    1000–2000 N/m), so the nominal recordings may move k1 inside that range; they must not
    move it out of it, and must name no effect.
    """
    soft = calibrate_simulator(_read(recordings["stiffness"])[:4], twin=4)
    k1 = soft.overrides.get("sponge.k1")
    truth = TRUTH["stiffness"]["sponge.k1"]
    assert k1 is not None, soft.parameter_rows()
    assert 0.7 * truth < k1 < 1000.0, soft.parameter_rows()
    assert any(p["outside_range"] for p in soft.parameter_rows() if p["name"] == "sponge.k1")
    none = calibrate_simulator(_read(recordings["none"])[:4], twin=4)
    assert 1000.0 <= none.overrides.get("sponge.k1", 1500.0) <= 2000.0, none.parameter_rows()
    assert none.effects == [], none.effects


def test_calibrate_end_to_end(recordings: dict[str, Path], backbone: Path, tmp_path: Path
                              ) -> None:
    out = tmp_path / "cal"
    res = CliRunner().invoke(build(), [
        "calibrate", str(recordings["stiffness"]), "--out", str(out), "--model", str(backbone),
        "--k", "3", "--epochs", "1", "--train-trials", "4"])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "report.json").read_text())
    assert doc["k_support"] == 3
    assert len(doc["test"]) == 3
    assert not set(doc["support"]) & set(doc["test"])
    names = [r["name"] for r in doc["rows"]]
    assert names[:5] == ["nominal_z0", "nominal_adapted", "calibrated_z0", "calibrated_adapted",
                         "real_only"]
    assert all(r["test_rmse"] > 0 for r in doc["rows"])
    assert {p["name"] for p in doc["parameters"]} >= {"sponge.k1"}
    assert all({"name", "nominal", "calibrated"} <= set(p) for p in doc["parameters"])
    assert isinstance(doc["effects"], list)
    md = (out / "report.md").read_text()
    assert "held-out" in md
    assert "heldout_trial.png" in md
    assert (out / "heldout_trial.png").stat().st_size > 10_000


@pytest.mark.parametrize(("setup", "message"), [
    ("mixed", "one regime"),
    ("few", "at least one held out"),
    ("empty", "no .csv or .parquet"),
])
def test_bad_recordings_exit_2(recordings: dict[str, Path], backbone: Path, tmp_path: Path,
                               setup: str, message: str) -> None:
    folder = tmp_path / "real"
    folder.mkdir()
    if setup == "mixed":
        for p in sorted(recordings["none"].glob("*"))[:6]:
            (folder / p.name).write_bytes(p.read_bytes())
        write_recordings(folder, "none", surface="wood", n=1, duration=DURATION,
                         first_seed=1)
    elif setup == "few":
        for p in sorted(recordings["none"].glob("*"))[:6]:
            (folder / p.name).write_bytes(p.read_bytes())
    res = CliRunner().invoke(build(), [
        "calibrate", str(folder), "--out", str(tmp_path / "out"), "--model", str(backbone),
        "--k", "5" if setup != "few" else "3"])
    assert res.exit_code == 2, res.output
    assert message in " ".join(res.output.split())
    assert not (tmp_path / "out" / "report.json").exists()


def test_model_must_be_an_artifact_set(recordings: dict[str, Path], tmp_path: Path) -> None:
    res = CliRunner().invoke(build(), ["calibrate", str(recordings["none"]), "--out",
                                       str(tmp_path / "o"), "--model", str(tmp_path)])
    assert res.exit_code == 2
    assert "artifacts.json" in res.output
