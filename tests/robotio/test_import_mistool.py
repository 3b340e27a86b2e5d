"""`tipforce import mis-tool` on files written here in the published layout (known offsets and
gains), and on a few of the published recordings in ../shared when they are there."""

from __future__ import annotations

import json
import lzma
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from robotio.cli import register
from robotio.errors import RobotIOError
from robotio.mistool import (
    ANGLE_CHANNELS,
    RATE_CHANNELS,
    condition_folders,
    data_files,
    fit_offsets,
    folder_context,
    folder_pose,
    mis_tool_schema,
    read_file,
)
from robotio.mistool_import import grid_cells, import_mis_tool, offsets_table
from signals.dataset import Dataset
from signals.trial import read_trial

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "mis-tool"
COUNT_MNM = 3.9811e-5 * 1e3  # mN·m per Futek count
SECONDS = 2.0
SINE_HZ = 1.0  # whole cycles in SECONDS: a trial's mean holds no sine
HEADER = [
    "%This file containts data collection taken by the tests",
    "%Used left spindle of tool number 4 Lot X with a 0.30 Hz Sine wave was implemented with "
    "and amplitude of 30.00 degrees, and a reaction torque of 20.00 percent torque",
    "%torque0AverageTorque=338.56",
    "%Back-end Time [ms], Back-end CUI Encoder [counts], Back-end Futek Torque [counts], "
    "Measured Current [Amps], Front-end Maxon Encoder [counts], Front-end Futek Torque "
    "[counts], Front-end Command [amps?], Back-end Command [-1:1], Back-end Maxon [counts], "
    "Trajectory Target [counts?]",
]
README = ("This is a roll of 0 degrees (i.e. 90 degrees on the outer ring of the protractor)\n"
          "This is a pitch of +30 degrees\n")


@dataclass(frozen=True)
class Rig:
    """Known sensor offsets (at zero load command) and gains per ampere of load command."""

    tau_in: tuple[float, float] = (510.0, 2000.0)  # counts, counts/A
    current: tuple[float, float] = (0.05, 0.8)  # A, A/A
    tau_jaw: tuple[float, float] = (-300.0, -5000.0)  # counts, counts/A
    theta_amp: float = 400.0  # CUI counts
    motor_amp: float = 2.0  # rad after the gearbox


RIG = Rig()


def load_command(load: int) -> float:
    return 0.1 * (load + 1)


def rows(load_cmd: float, rig: Rig = RIG, seconds: float = SECONDS) -> np.ndarray:
    """Return the ten published columns at 1 kHz for one trial."""
    n = round(seconds * 1000)
    t = np.arange(n) / 1000.0
    s = np.sin(2 * np.pi * SINE_HZ * t)
    c = np.cos(2 * np.pi * SINE_HZ * t)
    cols = [
        t,
        rig.theta_amp * s + 1000.0,
        rig.tau_in[0] + rig.tau_in[1] * load_cmd + 300.0 * c,
        rig.current[0] + rig.current[1] * load_cmd + 0.2 * s,
        100.0 * s,
        rig.tau_jaw[0] + rig.tau_jaw[1] * load_cmd + 250.0 * c,
        np.full(n, load_cmd),
        0.5 * s,
        rig.motor_amp * s * (4196 * 35) / (2 * np.pi),
        rig.theta_amp * s + 1000.0,
    ]
    return np.column_stack(cols)


def write_file(path: Path, data: np.ndarray, *, header: list[str] = HEADER) -> Path:
    """Write a recording as published: `%` lines, then comma-separated rows (xz if .xz)."""
    lines = [*header, *(",".join(f"{v:.6f}" if j else f"{v:.3f}" for j, v in enumerate(r))
                        for r in data)]
    text = "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".xz":
        with lzma.open(path, "wt", encoding="utf-8") as fh:
            fh.write(text)
    else:
        path.write_text(text)
    return path


def write_folder(root: Path, name: str, names: list[str], *, readme: str | None = README,
                 loads: list[int] | None = None) -> Path:
    """Write a condition folder; each file's load command from its name's last digit."""
    folder = root / name
    for k, fname in enumerate(names):
        load = int(fname.split(".")[0][-1]) if loads is None else loads[k]
        write_file(folder / fname, rows(load_command(load)))
    if readme is not None:
        (folder / "ReadME.txt").write_text(readme)
    return folder


PITCH = "Tool_9_Maryland_R_Pitch_7"
PITCH_FILES = ["000.TXT", "001.TXT.xz", "012.TXT", "013.TXT.xz"]


@pytest.fixture
def pitch(tmp_path: Path) -> Path:
    write_folder(tmp_path / "src", PITCH, PITCH_FILES)
    return tmp_path / "src" / PITCH


def want_offset(channel: str) -> float:
    off = float(getattr(RIG, channel)[0])
    return off if channel == "current" else off * COUNT_MNM


def want_gain(channel: str) -> float:
    gain = float(getattr(RIG, channel)[1])
    return gain if channel == "current" else gain * COUNT_MNM


# -- one file -------------------------------------------------------------------------------

def test_read_file_header_grid_and_units(pitch: Path) -> None:
    raw = read_file(pitch / "013.TXT.xz")
    assert raw.data.shape == (2000, 10)
    assert raw.header[1].startswith("Used left spindle of tool number 4")
    assert raw.nominal == {"freq_hz": 0.3, "amplitude_deg": 30.0, "load_pct": 20.0}
    assert raw.grid == {"stop": 0, "speed": 1, "load": 3}
    assert read_file(pitch / "000.TXT").grid == {"stop": 0, "speed": 0, "load": 0}


def test_channels_unit_conversions(tmp_path: Path) -> None:
    one = np.array([[0.0, 8192, 1000, 0.25, 4000, -2000, 0.3, -0.5, 4196 * 35, 4096],
                    [0.001, 2048, 0, 0.0, 1000, 0, 0.3, 0.5, -4196 * 35 / 2, 0]])
    raw = read_file(write_file(tmp_path / "01.TXT", one))
    assert raw.grid == {"speed": 0, "load": 1}
    ch = raw.channels()
    assert set(ch) == {"t", "theta_in", "tau_in", "current", "command", "theta_motor", "target",
                       "tau_jaw", "gt_theta_jaw", "gt_load_command"}
    np.testing.assert_allclose(ch["t"], [0.0, 0.001])
    np.testing.assert_allclose(ch["theta_in"], [2 * np.pi, np.pi / 2])  # 8192 counts / rev
    np.testing.assert_allclose(ch["tau_in"], [39.811, 0.0])  # 3.9811e-5 N·m / count → mN·m
    np.testing.assert_allclose(ch["current"], [0.25, 0.0])
    np.testing.assert_allclose(ch["command"], [-0.5, 0.5])
    np.testing.assert_allclose(ch["theta_motor"], [2 * np.pi, -np.pi])  # 4196·35 / rev
    np.testing.assert_allclose(ch["target"], [np.pi, 0.0])
    np.testing.assert_allclose(ch["tau_jaw"], [-79.622, 0.0])
    np.testing.assert_allclose(ch["gt_theta_jaw"], [2 * np.pi, np.pi / 2])  # 4000 / rev
    np.testing.assert_allclose(ch["gt_load_command"], [0.3, 0.3])


def test_nominal_and_grid_absent(tmp_path: Path) -> None:
    raw = read_file(write_file(tmp_path / "take_a.TXT", rows(0.1, seconds=0.01),
                               header=["%no facts here"]))
    assert raw.nominal == {}
    assert raw.grid == {}
    assert read_file(write_file(tmp_path / "1234.TXT", rows(0.1, seconds=0.01))).grid == {}


def test_row_with_nine_values_names_file_and_row(tmp_path: Path) -> None:
    path = write_file(tmp_path / "013.TXT", rows(0.1, seconds=0.05))
    lines = path.read_text().splitlines()
    lines[14] = lines[14].rsplit(",", 1)[0]  # line 15: 9 values
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RobotIOError) as err:
        read_file(path)
    assert str(err.value) == "013.TXT, row 15: 9 values, expected 10 comma-separated columns"
    assert (err.value.source, err.value.row) == ("013.TXT", 15)


def test_non_number_names_file_and_row(tmp_path: Path) -> None:
    path = write_file(tmp_path / "02.TXT.xz", rows(0.1, seconds=0.05))
    with lzma.open(path, "rt") as fh:
        lines = fh.read().splitlines()
    parts = lines[7].split(",")
    parts[3] = "abc"
    lines[7] = ",".join(parts)
    with lzma.open(path, "wt") as fh:
        fh.write("\n".join(lines) + "\n")
    with pytest.raises(RobotIOError) as err:
        read_file(path)
    assert str(err.value) == ("02.TXT.xz, row 8: not a number (could not convert string to "
                              "float: 'abc')")


def test_nan_names_its_row(tmp_path: Path) -> None:
    data = rows(0.1, seconds=0.05)
    data[9, 5] = np.nan
    with pytest.raises(RobotIOError, match=r"^00.TXT, row 14: a value is NaN or infinite$"):
        read_file(write_file(tmp_path / "00.TXT", data))


def test_unreadable_and_empty_files(tmp_path: Path) -> None:
    bad = tmp_path / "00.TXT.xz"
    bad.write_bytes(b"not xz at all")
    with pytest.raises(RobotIOError, match=r"00.TXT.xz: cannot read the file \("):
        read_file(bad)
    short = write_file(tmp_path / "01.TXT", rows(0.1, seconds=0.001))
    with pytest.raises(RobotIOError, match=r"^01.TXT: 1 data row\(s\); a trial needs more$"):
        read_file(short)


# -- folders --------------------------------------------------------------------------------

def test_folder_context_pose_and_files(pitch: Path) -> None:
    assert folder_context(pitch) == {"instrument": "Tool_9_Maryland", "jaw": "R",
                                     "condition": "Pitch_7"}
    assert folder_context(Path("Tool_4_Maryland_L_4"))["condition"] == "4"
    pose, text = folder_pose(pitch)
    assert pose == {"roll_deg": 0.0, "pitch_deg": 30.0}
    assert text == README.strip()
    assert [f.name for f in data_files(pitch)] == PITCH_FILES
    assert condition_folders(pitch.parent) == [pitch]
    assert condition_folders(pitch) == [pitch]


@pytest.mark.parametrize(("name", "labels"), [
    ("Tool_5_Maryland_Bipolar_R_4", ("Tool_5_Maryland_Bipolar", "R", "4")),
    ("Tool_4_Maryland_l_Pitch_2", ("Tool_4_Maryland", "L", "Pitch_2")),
    ("Tool_4_Maryland_L_Roll 1 (redo)", ("Tool_4_Maryland", "L", "Roll_1__redo")),
    ("Tool_4_Large Needle_R_[5]", ("Tool_4_Large_Needle", "R", "5")),
])
def test_folder_names_give_label_safe_values(name: str, labels: tuple[str, str, str]) -> None:
    ctx = folder_context(Path(name))
    assert (ctx["instrument"], ctx["jaw"], ctx["condition"]) == labels
    assert mis_tool_schema().context(ctx) == ctx  # every value a valid label value


def test_folder_without_readme_has_no_pose(tmp_path: Path) -> None:
    folder = write_folder(tmp_path, "Tool_4_Maryland_L_4", ["00.TXT", "01.TXT"], readme=None)
    assert folder_pose(folder) == ({}, "")


def test_folder_not_matching_the_pattern(tmp_path: Path) -> None:
    folder = tmp_path / "Session_A"
    with pytest.raises(RobotIOError) as err:
        folder_context(folder)
    assert str(err.value) == (
        f"{folder}: folder name is not Tool_<n>_<type>_<jaw>_<condition> (e.g. "
        "Tool_4_Maryland_L_Pitch_2); pass --context instrument=…,jaw=…,condition=…")


def test_condition_folders_errors(tmp_path: Path) -> None:
    with pytest.raises(RobotIOError, match=r": no such folder$"):
        condition_folders(tmp_path / "nope")
    (tmp_path / "empty" / "sub").mkdir(parents=True)
    with pytest.raises(RobotIOError, match=r"empty: no recordings \(\*.TXT or \*.TXT.xz\) in "
                                           r"the folder or its sub-folders$"):
        condition_folders(tmp_path / "empty")


def test_fit_offsets_recovers_the_intercepts(pitch: Path) -> None:
    offs = fit_offsets([read_file(f) for f in data_files(pitch)])
    assert set(offs.values) == {"tau_in", "current", "tau_jaw"}
    for name in offs.values:
        assert offs.values[name] == pytest.approx(want_offset(name), rel=1e-6, abs=1e-9)
        assert offs.gains[name] == pytest.approx(want_gain(name), rel=1e-6)
    assert offs.method.startswith("intercept of the trial means against the rig's load")
    assert offs.as_meta() == {"method": offs.method, "subtracted": offs.values,
                              "per_load_command": offs.gains}
    assert fit_offsets([read_file(pitch / "000.TXT")]).values == {}
    assert fit_offsets([], "none").method == "none: raw readings"


def test_fit_offsets_on_a_mirrored_spindle_with_another_gain(tmp_path: Path) -> None:
    # The source's kept-back conditions include the other jaw: its sensors read with the
    # opposite sign, and another instrument with another gain. Nothing assumes a sign.
    mirrored = Rig(tau_in=(-510.0, -2000.0), current=(-0.05, -0.8), tau_jaw=(300.0, 6250.0))
    folder = tmp_path / "Tool_5_Maryland_R_Pitch_1"
    for name in ("000.TXT", "001.TXT", "012.TXT", "013.TXT"):
        write_file(folder / name, rows(load_command(int(name[2])), mirrored))
    offs = fit_offsets([read_file(f) for f in data_files(folder)])
    for name in offs.values:
        off, gain = getattr(mirrored, name)
        scale = 1.0 if name == "current" else COUNT_MNM
        assert offs.values[name] == pytest.approx(off * scale, rel=1e-6, abs=1e-9)
        assert offs.gains[name] == pytest.approx(gain * scale, rel=1e-6)
    res = import_mis_tool(tmp_path, tmp_path / "out")
    assert res.folders[0].context == {"instrument": "Tool_5_Maryland", "jaw": "R",
                                      "condition": "Pitch_1"}


# -- the import -----------------------------------------------------------------------------

def trial_of(out: Path, regime: str, stem: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    tr = read_trial(out / regime / f"{stem}.parquet")
    return {c: tr.frame[c].to_numpy() for c in tr.frame.columns}, tr.meta


PITCH_REGIME = "Tool_9_Maryland__R__Pitch_7"


def test_import_labels_pose_grid_and_offsets(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch.parent, tmp_path / "out")
    assert res.schema == mis_tool_schema()
    assert [p.relative_to(tmp_path / "out").as_posix() for p in res.files] == [
        f"{PITCH_REGIME}/{s}.parquet" for s in ("000", "001", "012", "013")]
    (rep,) = res.folders
    assert (rep.folder, rep.trials, rep.splits) == (PITCH, 4, {"support": 4})
    assert rep.context == {"instrument": "Tool_9_Maryland", "jaw": "R", "condition": "Pitch_7"}
    assert rep.pose == {"roll_deg": 0.0, "pitch_deg": 30.0}
    cols, meta = trial_of(tmp_path / "out", PITCH_REGIME, "013")
    assert list(cols) == ["t", "omega_in", "omega_motor", "tau_in", "current", "command",
                          "tau_jaw", "gt_theta_jaw", "gt_load_command"]
    assert meta["context"] == rep.context
    assert meta["signal_schema"] == mis_tool_schema().to_dict()
    assert meta["split"] == "support"
    assert meta["trial_id"] == "013"
    assert meta["kind"] == "recorded"
    assert meta["pose"] == {"roll_deg": 0.0, "pitch_deg": 30.0}
    assert meta["grid"] == {"stop": 0, "speed": 1, "load": 3}
    assert meta["nominal"] == {"freq_hz": 0.3, "amplitude_deg": 30.0, "load_pct": 20.0}
    src = meta["source"]
    assert src["file"] == f"{PITCH}/013.TXT.xz"
    assert src["rows"] == 2000
    assert src["readme"] == README.strip()
    offsets = meta["offsets"]
    for name in ("tau_in", "current", "tau_jaw"):
        assert offsets["subtracted"][name] == pytest.approx(want_offset(name), rel=1e-6)
    # The offsets are subtracted: the trial means are the load's share alone.
    load = load_command(3)
    assert cols["gt_load_command"] == pytest.approx(np.full(100, load))
    for name in ("tau_in", "current", "tau_jaw"):
        assert cols[name].mean() == pytest.approx(want_gain(name) * load, rel=2e-3)
    ds = Dataset(tmp_path / "out")
    assert ds.schema == mis_tool_schema()
    assert ds.contexts() == [rep.context]
    assert grid_cells(ds.load(ds.entries)) == [(0, 0), (0, 1), (1, 2), (1, 3)]
    assert offsets_table(res.folders) == [{
        "folder": PITCH, "tau_in": round(want_offset("tau_in"), 3),
        "current": round(want_offset("current"), 3),
        "tau_jaw": round(want_offset("tau_jaw"), 3), "trials": 4, "n_support": 4}]


def test_offsets_none_keeps_raw_values(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch, tmp_path / "out", offsets="none")
    assert res.folders[0].offsets.values == {}
    cols, meta = trial_of(tmp_path / "out", PITCH_REGIME, "012")
    assert meta["offsets"] == {"method": "none: raw readings", "subtracted": {},
                               "per_load_command": {}}
    load = load_command(2)
    for name in ("tau_in", "current", "tau_jaw"):
        assert cols[name].mean() == pytest.approx(want_offset(name) + want_gain(name) * load,
                                                  rel=2e-3)


def test_single_load_folder_left_unzeroed(tmp_path: Path) -> None:
    folder = write_folder(tmp_path / "src", "Tool_9_Maryland_R_Roll_2", ["000.TXT", "010.TXT"])
    res = import_mis_tool(folder, tmp_path / "out")
    offs = res.folders[0].offsets
    assert offs.values == {}
    assert offs.method == ("none: the folder has a single load level, so a sensor offset "
                           "cannot be told from the load")
    cols, meta = trial_of(tmp_path / "out", "Tool_9_Maryland__R__Roll_2", "010")
    assert meta["offsets"]["method"] == offs.method
    assert cols["tau_in"].mean() == pytest.approx(
        want_offset("tau_in") + want_gain("tau_in") * load_command(0), rel=2e-3)


def test_resampled_to_50_hz_rates_are_the_angle_derivative(pitch: Path, tmp_path: Path) -> None:
    import_mis_tool(pitch, tmp_path / "all", channels="all")
    import_mis_tool(pitch, tmp_path / "default")
    cols, _ = trial_of(tmp_path / "all", PITCH_REGIME, "001")
    default, _ = trial_of(tmp_path / "default", PITCH_REGIME, "001")
    n = 100  # 2 s at 1 kHz (t 0 … 1.999) → 100 samples at 50 Hz
    assert len(cols["t"]) == n
    np.testing.assert_array_equal(cols["t"], np.arange(n) / 50.0)
    t = cols["t"]
    inner = slice(5, -5)  # away from the resampler's edges
    want_theta = RIG.theta_amp * 2 * np.pi / 8192 * np.sin(2 * np.pi * t) + 1000 * 2 * np.pi / 8192
    np.testing.assert_allclose(cols["theta_in"][inner], want_theta[inner], atol=2e-3)
    np.testing.assert_allclose(cols["target"][inner], want_theta[inner], atol=2e-3)
    np.testing.assert_allclose(cols["theta_motor"][inner],
                               RIG.motor_amp * np.sin(2 * np.pi * t)[inner], atol=1e-2)
    for angle, rate in (("theta_in", "omega_in"), ("theta_motor", "omega_motor")):
        d = np.diff(cols[angle]) * 50.0
        np.testing.assert_allclose(cols[rate], np.concatenate([d[:1], d]), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(default[rate], cols[rate], rtol=1e-9, atol=1e-12)
    # The backward difference is the derivative half a sample back.
    amp = RIG.theta_amp * 2 * np.pi / 8192 * 2 * np.pi
    np.testing.assert_allclose(cols["omega_in"][inner],
                               amp * np.cos(2 * np.pi * (t - 0.01))[inner], atol=0.02 * amp)
    for name in ("tau_in", "current", "command", "tau_jaw"):
        np.testing.assert_allclose(default[name], cols[name], rtol=1e-9, atol=1e-12)


def test_channels_all_adds_the_angles(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch, tmp_path / "out", channels="all")
    assert res.schema.name == "mis-tool-all"
    assert res.schema.feature_names == (
        "omega_in", "omega_motor", "tau_in", "current", "command", "theta_in", "theta_motor",
        "target")
    assert res.schema.channels == RATE_CHANNELS + ANGLE_CHANNELS
    assert mis_tool_schema().feature_names == tuple(c.name for c in RATE_CHANNELS)
    assert mis_tool_schema().groups() == {"velocity": ("omega_in", "omega_motor"),
                                          "torque": ("tau_in",),
                                          "current": ("current", "command")}
    cols, _ = trial_of(tmp_path / "out", PITCH_REGIME, "000")
    assert list(cols)[:9] == ["t", *res.schema.feature_names]
    with pytest.raises(ValueError, match=r"^channels 'some': expected default or all$"):
        mis_tool_schema(channels="some")  # type: ignore[arg-type]


def write_base(root: Path) -> Path:
    """A base folder of 2 speeds × 5 loads, two-digit names (speed, load), no ReadME."""
    return write_folder(root, "Tool_9_Maryland_R_4",
                        [f"{s}{lo}.TXT" for s in range(2) for lo in range(5)], readme=None)


def test_base_split_is_stratified(pitch: Path, tmp_path: Path) -> None:
    write_base(pitch.parent)
    res = import_mis_tool(pitch.parent, tmp_path / "out", base="4", val_fraction=0.2, seed=3)
    by = {r.folder: r for r in res.folders}
    assert by["Tool_9_Maryland_R_4"].splits == {"train": 8, "val": 2}
    assert by["Tool_9_Maryland_R_4"].pose == {}
    assert by[PITCH].splits == {"support": 4}
    ds = Dataset(tmp_path / "out")
    val = ds.load(ds.select(split="val"))
    cells = sorted((t.meta["grid"]["speed"], t.meta["grid"]["load"]) for t in val)
    assert [c[0] for c in cells] == [0, 1]  # one per speed
    assert cells[0][1] != cells[1][1]  # at two load levels
    assert all(t.context["condition"] == "4" for t in val)
    import_mis_tool(pitch.parent, tmp_path / "again", base="Tool_9_Maryland_R_4", seed=3)
    assert [e.split for e in Dataset(tmp_path / "again").entries] == [
        e.split for e in ds.entries]


def test_base_must_name_a_folder(pitch: Path, tmp_path: Path) -> None:
    with pytest.raises(RobotIOError) as err:
        import_mis_tool(pitch.parent, tmp_path / "out", base="Pitch_9")
    assert str(err.value) == (f"{pitch.parent}: --base 'Pitch_9' names no condition "
                              f"folder(s) here ({PITCH}); give the folder's full name")
    assert not (tmp_path / "out").exists()


def test_ambiguous_base_needs_the_folder_name(tmp_path: Path) -> None:
    src = tmp_path / "src"
    for name in ("Tool_9_Maryland_L_4", "Tool_9_Maryland_R_4"):
        write_folder(src, name, ["00.TXT", "01.TXT", "10.TXT", "11.TXT"], readme=None)
    with pytest.raises(RobotIOError) as err:
        import_mis_tool(src, tmp_path / "out", base="4")
    assert str(err.value) == (f"{src}: --base '4' names 2 condition folder(s) here "
                              "(Tool_9_Maryland_L_4, Tool_9_Maryland_R_4); give the folder's "
                              "full name")
    res = import_mis_tool(src, tmp_path / "out", base="Tool_9_Maryland_R_4")
    assert {r.folder: r.splits for r in res.folders} == {
        "Tool_9_Maryland_L_4": {"support": 4}, "Tool_9_Maryland_R_4": {"train": 3, "val": 1}}
    doc = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert doc["imports"][0]["source"]["base"] == "Tool_9_Maryland_R_4"


def test_reimport_is_idempotent(pitch: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = import_mis_tool(pitch, out)
    doc1 = json.loads((out / "manifest.json").read_text())
    bytes1 = {p.name: p.read_bytes() for p in first.files}
    second = import_mis_tool(pitch, out)
    doc2 = json.loads((out / "manifest.json").read_text())
    assert second.files == first.files
    assert doc2["trials"] == doc1["trials"]
    assert len(doc2["trials"]) == 4
    assert {p.name: p.read_bytes() for p in second.files} == bytes1
    assert len(doc2["imports"]) == 2


def test_import_into_another_schema_refused(pitch: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    import_mis_tool(pitch, out)
    # The manifest's trials lack the angles the new import would add.
    with pytest.raises(ValueError, match=r"manifest.json holds trials of another schema "
                                         r"\(channels: missing \['theta_in', 'theta_motor', "
                                         r"'target'\], extra \[\]\); import into a new --out "
                                         r"folder$"):
        import_mis_tool(pitch, out, channels="all")


def test_folder_not_matching_needs_context(tmp_path: Path) -> None:
    folder = write_folder(tmp_path / "src", "Session_A", ["00.TXT", "01.TXT"])
    with pytest.raises(RobotIOError, match=r"Session_A: folder name is not Tool_<n>_<type>"):
        import_mis_tool(folder, tmp_path / "out")
    with pytest.raises(RobotIOError, match=r"folder name is not"):
        import_mis_tool(folder, tmp_path / "out", context={"jaw": "L"})
    res = import_mis_tool(folder, tmp_path / "out",
                          context={"instrument": "Tool_2_Maryland", "jaw": "L",
                                   "condition": "bench"})
    assert res.folders[0].context == {"instrument": "Tool_2_Maryland", "jaw": "L",
                                      "condition": "bench"}
    assert res.files[0].parent.name == "Tool_2_Maryland__L__bench"


def test_context_overrides_folder_labels(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch, tmp_path / "out", context={"jaw": "L"})
    assert res.folders[0].context == {"instrument": "Tool_9_Maryland", "jaw": "L",
                                      "condition": "Pitch_7"}
    with pytest.raises(Exception, match=r"folder Tool_9_Maryland_R_Pitch_7: undeclared "
                                        r"label\(s\) \['tool'\]"):
        import_mis_tool(pitch, tmp_path / "o2", context={"tool": "x"})


def test_progress_counts_every_file(pitch: Path, tmp_path: Path) -> None:
    seen: list[tuple[str, int, int]] = []
    import_mis_tool(pitch, tmp_path / "out", progress=lambda f, d, t: seen.append((f, d, t)))
    assert seen == [(PITCH, k, 4) for k in range(1, 5)]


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
    assert f"wrote 4 trials at 50 Hz; manifest {out / 'manifest.json'}" in text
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
