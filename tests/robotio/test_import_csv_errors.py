"""`tipforce import csv` errors: each names the mapping file and entry, or the log's column
and row."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robotio.csv_import import import_csv
from robotio.csv_mapping import read_mapping
from robotio.errors import (
    MappingError,
    MissingColumnError,
    RobotIOError,
    StampError,
    TooShortError,
    ValueFormatError,
)
from tests.robotio.csv_builders import arm_columns, arm_log, arm_mapping, write_log

PEG = {"peg": "round"}


def mapping_file(tmp_path: Path, text: str | None = None) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(arm_mapping() if text is None else text)
    return path


def replace_nth(text: str, old: str, new: str, n: int) -> str:
    """Replace the n-th (1-based) occurrence of ``old``."""
    parts = text.split(old)
    return old.join(parts[:n]) + new + old.join(parts[n:])


@pytest.mark.parametrize(("edit", "says"), [
    (lambda s: replace_nth(s, 'column = "joint_pos_2"\n', "", 1), "channel 3: no 'column'"),
    (lambda s: s.replace('column = "joint_pos_1"', 'colum = "joint_pos_1"'),
     "channel 2: unknown key 'colum'; expected name, column, unit"),
    (lambda s: replace_nth(s, 'unit = "rad"\n', "", 4), "channel 4: no 'unit'"),
    (lambda s: s.replace('name = "q5"', 'name = "q 5"'), "channel 5: invalid name 'q 5'"),
    (lambda s: s.replace('name = "q6"', 'name = "q1"'),
     "channel 6: name 'q1' already used by channel 1"),
    (lambda s: s.replace("offset = -0.5", 'offset = "-0.5"', 1),
     "channel 8: 'offset' must be a finite number, got '-0.5'"),
    (lambda s: s.replace("sample_rate_hz = 200.0\n", ""), "schema: no 'sample_rate_hz'"),
    (lambda s: s.replace('["robot", "peg"]', "[]"), "schema: 'context_labels' is empty"),
    (lambda s: s.replace('delimiter = ","', 'delimiter = ";;"'),
     "file: 'delimiter' must be one character"),
    (lambda s: s.replace('delimiter = ","', 'delimiter = ";"').replace('"."', '";"'),
     "file: 'delimiter' ';', 'decimal' ';' and 'comment' None must be different"),
    (lambda s: s.replace("scale = 0.001 }", "scale = 0.001, rate_hz = 1000 }"),
     "file.time: give exactly one of 'column'"),
    (lambda s: s.replace('name = "force"', 'name = "q2"'),
     "label: name 'q2' already used by channel 2"),
    (lambda s: s.replace('robot = "panda"', 'gripper = "soft"'),
     "context: undeclared label 'gripper'; [schema] context_labels are ['robot', 'peg']"),
    (lambda s: s.replace("[context]", "[contexts]"), "unknown table [contexts]"),
    (lambda s: s.replace('[[channel]]\nname = "q1"', '[[channel]]\nname = q1', 1),
     "not a TOML file (Invalid value (at line"),
])
def test_mapping_errors_name_the_file_and_entry(tmp_path: Path, edit: object,
                                                says: str) -> None:
    assert callable(edit)
    path = mapping_file(tmp_path, edit(arm_mapping()))
    with pytest.raises(MappingError) as err:
        read_mapping(path)
    assert str(err.value).startswith(f"{path}: ")
    assert says in str(err.value)


def test_a_missing_column_is_named_with_the_files_columns(tmp_path: Path) -> None:
    cols = arm_columns(np.arange(1500) / 1000.0)
    del cols["joint_eff_3"]
    log = write_log(tmp_path / "run.csv", cols)
    with pytest.raises(MissingColumnError) as err:
        import_csv([log], mapping_file(tmp_path), tmp_path / "ds", context=PEG)
    msg = str(err.value)
    assert msg.startswith(f"{log}, column 'joint_eff_3': no such column (wanted by channel 11 "
                          f"of {tmp_path / 'robot.toml'})")
    assert "the file's columns: stamp_ms, joint_pos_0, joint_pos_1" in msg
    assert not (tmp_path / "ds").exists()


def test_a_wrong_delimiter_is_hinted(tmp_path: Path) -> None:
    log = arm_log(tmp_path / "run.csv", 1.5, delimiter=";")
    with pytest.raises(MissingColumnError, match=r"column 'stamp_ms'.*one column: is \[file\] "
                                                 r"delimiter ',' right\?"):
        import_csv([log], mapping_file(tmp_path), tmp_path / "ds", context=PEG)


@pytest.mark.parametrize(("cell", "says"), [
    ("n/a", "the value 'n/a' is not a finite number"),
    ("", "the value is empty"),
    ("nan", "the value 'nan' is not a finite number"),
])
def test_a_bad_cell_is_named_with_its_row_and_line(tmp_path: Path, cell: str,
                                                   says: str) -> None:
    # Two comment lines and the header come before the data: row 57 is line 60.
    text = arm_mapping(comment="#")
    log = arm_log(tmp_path / "run.csv", 1.5, preamble=["# my logger", "# 1 kHz"],
                  edit={(56, "joint_pos_3"): cell})
    with pytest.raises(ValueFormatError) as err:
        import_csv([log], mapping_file(tmp_path, text), tmp_path / "ds", context=PEG)
    assert str(err.value) == f"{log}, column 'joint_pos_3', row 57: {says} (line 60 of the file)"


def test_time_that_does_not_increase_is_named(tmp_path: Path) -> None:
    log = arm_log(tmp_path / "run.csv", 1.5, edit={(100, "stamp_ms"): "5099"})
    with pytest.raises(StampError) as err:
        import_csv([log], mapping_file(tmp_path), tmp_path / "ds", context=PEG)
    assert str(err.value).startswith(
        f"{log}, column 'stamp_ms', row 101: time repeats: 5.099000 s after 5.099000 s "
        "(line 102 of the file)")


def test_too_short_logs_are_refused(tmp_path: Path) -> None:
    one = write_log(tmp_path / "one.csv", arm_columns(np.zeros(1)))
    with pytest.raises(TooShortError, match=r"one.csv: 1 data row\(s\); a trial needs at "
                                            "least 2"):
        import_csv([one], mapping_file(tmp_path), tmp_path / "ds", context=PEG)
    half = arm_log(tmp_path / "half.csv", 0.5)
    with pytest.raises(TooShortError, match=r"half.csv: no stretch .* for 1 s .*smaller "
                                            r"--min-seconds \(now 1\)"):
        import_csv([half], mapping_file(tmp_path), tmp_path / "ds", context=PEG)


def test_context_labels_are_checked(tmp_path: Path) -> None:
    log = arm_log(tmp_path / "run.csv", 1.5)
    path = mapping_file(tmp_path)
    with pytest.raises(RobotIOError, match=r"--context names undeclared label\(s\) "
                                           r"\['gripper'\]; schema 'franka-peg'"):
        import_csv([log], path, tmp_path / "ds", context={**PEG, "gripper": "soft"})
    with pytest.raises(RobotIOError, match=r"no value for context label\(s\) \['peg'\]: give "
                                           "them in \\[context\\]"):
        import_csv([log], path, tmp_path / "ds")
    with pytest.raises(RobotIOError, match="invalid value 'round peg' for context label 'peg'"):
        import_csv([log], path, tmp_path / "ds", context={"peg": "round peg"})
    with pytest.raises(RobotIOError, match="--split 'training': expected one of train, val"):
        import_csv([log], path, tmp_path / "ds", context=PEG, split="training")
    assert not (tmp_path / "ds").exists()


def test_one_bad_log_writes_nothing(tmp_path: Path) -> None:
    good = arm_log(tmp_path / "good.csv", 1.5)
    bad = arm_log(tmp_path / "bad.csv", 1.5, edit={(3, "ft_z"): "x"})
    with pytest.raises(ValueFormatError, match=r"bad\.csv, column 'ft_z', row 4"):
        import_csv([good, bad], mapping_file(tmp_path), tmp_path / "ds", context=PEG)
    assert not (tmp_path / "ds").exists()
