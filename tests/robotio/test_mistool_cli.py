"""`tipforce import mis-tool` on the command line, and on a few published recordings."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from robotio.cli import register
from robotio.mistool_import import import_mis_tool
from signals.dataset import Dataset
from tests.robotio.mistool_rig import (
    PITCH,
    SHARED,
    want_offset,
    write_base,
    write_folder,
)

# -- the CLI --------------------------------------------------------------------------------

def cli() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


@pytest.fixture
def root(monkeypatch: pytest.MonkeyPatch) -> typer.Typer:
    """The root `tipforce` command as the console script builds it (app.cli)."""
    from app import cli as root_cli
    return root_cli.build()


def flat(text: str) -> str:
    """Join rich's wrapped lines back into one line of words."""
    return " ".join(text.split())


def test_cli_imports_and_prints_a_summary(root: typer.Typer, pitch: Path, tmp_path: Path
                                          ) -> None:
    out = tmp_path / "out"
    r = CliRunner().invoke(root, ["import", "mis-tool", str(pitch.parent), "--out", str(out),
                                   "--rate", "50"])
    assert r.exit_code == 0, r.output
    text = flat(r.output)
    offs = ", ".join(f"{k} {want_offset(k):+.3f}" for k in ("tau_in", "current", "tau_jaw"))
    assert (f"{PITCH}: 4 trials (support 4); offsets {offs}; pose roll_deg +0, pitch_deg +30"
            in text)
    assert "wrote 4 trials at 50 Hz; manifest" in text
    # rich breaks a path longer than the line anywhere: compare it without the breaks
    assert f"manifest{out / 'manifest.json'}" in "".join(r.output.split())
    assert len(Dataset(out).entries) == 4


def test_cli_options_base_offsets_channels(pitch: Path, tmp_path: Path) -> None:
    write_base(pitch.parent)
    out = tmp_path / "out"
    r = CliRunner().invoke(cli(), ["import", "mis-tool", str(pitch.parent), "--out", str(out),
                                   "--base", "4", "--offsets", "none", "--channels", "all",
                                   "--format", "csv"])
    assert r.exit_code == 0, r.output
    text = flat(r.output)
    assert "Tool_9_Maryland_R_4: 10 trials (train 8, val 2); offsets none" in text
    assert "wrote 14 trials at 50 Hz" in text
    ds = Dataset(out)
    assert ds.schema.name == "mis-tool-all"
    assert ds.entries[0].file.endswith(".csv")


def test_cli_bad_folder_exits_2(root: typer.Typer, tmp_path: Path) -> None:
    folder = write_folder(tmp_path / "src", "Session_A", ["00.TXT", "01.TXT"])
    r = CliRunner().invoke(root, ["import", "mis-tool", str(folder), "--out",
                                   str(tmp_path / "out")])
    assert r.exit_code == 2
    assert "error: " + f"{folder}: folder name is not Tool_<n>_<type>_<jaw>_<condition>" in flat(
        r.output)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("option", "value", "message"), [
    ("--channels", "some", "--channels 'some': expected default or all"),
    ("--offsets", "zero", "--offsets 'zero': expected fit or none"),
    ("--format", "hdf5", "--format 'hdf5': expected parquet or csv"),
    ("--context", "jaw", "--context 'jaw': expected LABEL=VALUE"),
])
def test_cli_bad_options_exit_2(pitch: Path, tmp_path: Path, option: str, value: str,
                                message: str) -> None:
    r = CliRunner().invoke(cli(), ["import", "mis-tool", str(pitch), "--out",
                                   str(tmp_path / "out"), option, value])
    assert r.exit_code == 2
    assert f"error: {message}" in flat(r.output)


def test_cli_context_for_an_unnamed_folder(tmp_path: Path) -> None:
    folder = write_folder(tmp_path / "src", "Session_A", ["00.TXT", "01.TXT"])
    r = CliRunner().invoke(cli(), ["import", "mis-tool", str(folder), "--out",
                                   str(tmp_path / "out"), "--context",
                                   "instrument=Tool_2_Maryland,jaw=L", "--context",
                                   "condition=bench"])
    assert r.exit_code == 0, r.output
    assert Dataset(tmp_path / "out").contexts() == [
        {"instrument": "Tool_2_Maryland", "jaw": "L", "condition": "bench"}]



# -- the published recordings ---------------------------------------------------------------

REAL = {"Tool_4_Maryland_L_4": ["00.TXT.xz", "01.TXT.xz"],
        "Tool_4_Maryland_L_Roll_1": ["000.TXT.xz", "001.TXT.xz", "ReadME.txt"]}


def test_real_recordings_subset(tmp_path: Path) -> None:
    if not all((SHARED / d / f).exists() for d, files in REAL.items() for f in files):
        pytest.skip(f"the published mis-tool recordings are not in {SHARED}")
    src = tmp_path / "src"
    for d, files in REAL.items():
        (src / d).mkdir(parents=True)
        for f in files:
            shutil.copyfile(SHARED / d / f, src / d / f)
    res = import_mis_tool(src, tmp_path / "out", base="4")
    by = {r.folder: r for r in res.folders}
    base, roll = by["Tool_4_Maryland_L_4"], by["Tool_4_Maryland_L_Roll_1"]
    assert base.context == {"instrument": "Tool_4_Maryland", "jaw": "L", "condition": "4"}
    assert roll.context == {"instrument": "Tool_4_Maryland", "jaw": "L", "condition": "Roll_1"}
    assert base.pose == {}
    assert roll.pose == {"roll_deg": -90.0}
    assert base.splits == {"train": 1, "val": 1}
    assert roll.splits == {"support": 2}
    for rep in (base, roll):  # two load levels per folder: offsets fitted
        assert set(rep.offsets.values) == {"tau_in", "current", "tau_jaw"}
        assert all(math.isfinite(v) for v in rep.offsets.values.values())
        assert rep.offsets.method.startswith("intercept")
    ds = Dataset(tmp_path / "out")
    assert ds.schema.sample_rate_hz == 50.0
    for trial in ds.load(ds.entries):
        t = trial.frame["t"].to_numpy()
        assert np.diff(t) == pytest.approx(np.full(len(t) - 1, 0.02))
        assert 19.0 < len(t) / 50.0 < 20.1  # about 20 s per trial
        assert np.isfinite(trial.features()).all()
        assert trial.has_label
        assert trial.meta["nominal"]["freq_hz"] > 0
