"""`tipforce import mis-tool` reads one published file and one condition folder."""

from __future__ import annotations

import lzma
from pathlib import Path

import numpy as np
import pytest

from robotio.errors import RobotIOError
from robotio.mistool import (
    condition_folders,
    data_files,
    fit_offsets,
    folder_context,
    folder_pose,
    mis_tool_schema,
    read_file,
)
from robotio.mistool_import import import_mis_tool
from tests.robotio.mistool_rig import (
    COUNT_MNM,
    PITCH_FILES,
    README,
    Rig,
    load_command,
    rows,
    want_gain,
    want_offset,
    write_file,
    write_folder,
)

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
