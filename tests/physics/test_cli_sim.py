"""`tipforce simulate` and `tipforce plot` end to end on a couple of short trials."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from physics.cli import register
from physics.trial import read_trial


@pytest.fixture(scope="module")
def app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


def _run(app: typer.Typer, *args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


def test_simulate_one_regime_then_replay_and_plot(app: typer.Typer, tmp_path: Path) -> None:
    out = tmp_path / "data"
    code, text = _run(app, "simulate", "--out", str(out), "--surface", "steel", "--tool", "hard",
                      "--trials", "2", "--format", "csv", "--set", "motion.duration=5",
                      "--effects", "-depth_modulation", "--workers", "1")
    assert code == 0, text
    manifest = json.loads((out / "manifest.json").read_text())
    assert [t["file"] for t in manifest["trials"]] == [
        "steel__hard/trial_0000.csv", "steel__hard/trial_0001.csv"]
    trial = read_trial(out / "steel__hard" / "trial_0000.csv")
    assert trial.meta["params"]["motion.duration"] == 5.0
    assert trial.meta["effects"]["depth_modulation"] is False
    assert (out / "steel__hard" / "trial_0000.json").exists()

    replayed = tmp_path / "replayed.parquet"
    code, text = _run(app, "simulate", "--replay", str(out / "steel__hard" / "trial_0000.csv"),
                      "--out", str(replayed))
    assert code == 0, text
    assert read_trial(replayed).meta["kind"] == "replayed"

    png = tmp_path / "trial.png"
    code, text = _run(app, "plot", str(replayed), "--out", str(png))
    assert code == 0, text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("args", "message"), [
    (("--set", "sponge.nope=1"), "unknown parameter"),
    (("--set", "motion.speed"), "key=value"),
    (("--effects", "+warp_drive"), "unknown effect"),
    (("--format", "xml"), "parquet or csv"),
    (("--surface", "glass"), "unknown surface"),
])
def test_simulate_rejects_bad_options_with_a_message(app: typer.Typer, tmp_path: Path,
                                                     args: tuple[str, ...], message: str) -> None:
    code, text = _run(app, "simulate", "--out", str(tmp_path), *args)
    assert code == 2
    assert message in text


def test_replay_needs_an_output_file(app: typer.Typer, tmp_path: Path) -> None:
    code, text = _run(app, "simulate", "--replay", str(tmp_path / "x.parquet"))
    assert code == 2
    assert "--out FILE2" in text


def test_report_needs_a_dataset_at_out(app: typer.Typer, tmp_path: Path) -> None:
    code, text = _run(app, "simulate", "--report", "--out", str(tmp_path))
    assert code == 2
    assert "manifest.json" in text
