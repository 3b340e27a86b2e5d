"""RTDE logs as recorders really write them (issue 31): exact repeated rows are dropped with
a note, any delimiter is read (UR's own recorder writes spaces), and `robot stream
--replay` scales a volts FSR column to counts as the import does.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from physics.trial import read_trial
from robotio.cli import register
from robotio.errors import MissingColumnError, StampError
from robotio.importers import import_rtde
from robotio.sources import LogSource
from tests.robotio.builders import write_rtde_csv


def _frame(path: Path) -> np.ndarray:
    return read_trial(path).frame.to_numpy()


def test_exact_repeated_rows_are_dropped_with_a_note(tmp_path: Path) -> None:
    def repeat(rows: np.ndarray) -> np.ndarray:
        return np.insert(rows, [101, 301, 301], rows[[100, 300, 300]], axis=0)

    clean = import_rtde(write_rtde_csv(tmp_path / "clean.csv"), tmp_path / "a",
                        surface="steel", tool="soft")
    dup = import_rtde(write_rtde_csv(tmp_path / "dup.csv", rows_hook=repeat), tmp_path / "b",
                      surface="steel", tool="soft")
    np.testing.assert_array_equal(_frame(dup.files[0]), _frame(clean.files[0]))
    notes = read_trial(dup.files[0]).meta["notes"]
    assert any(re.search(r"dropped 3 row\(s\) that repeat .*line 103 of dup\.csv", n)
               for n in notes), notes

    def restamp(rows: np.ndarray) -> np.ndarray:  # a repeated stamp, other values
        rows = np.insert(rows, 201, rows[200], axis=0)
        rows[201, 1] += 0.5
        rows = np.insert(rows, 101, rows[100], axis=0)  # an exact repeat before it
        return rows

    with pytest.raises(StampError, match=r"row 202.*line 204.*this one differs"):
        import_rtde(write_rtde_csv(tmp_path / "bad.csv", rows_hook=restamp), tmp_path / "c",
                    surface="steel", tool="soft")


@pytest.mark.parametrize(("name", "sep"), [("spaces", "  "), ("space", " "), ("tab", "\t"),
                                           ("semicolon", ";")])
def test_any_delimiter_reads_the_same_trial(tmp_path: Path, name: str, sep: str) -> None:
    log = write_rtde_csv(tmp_path / "log.csv")
    want = import_rtde(log, tmp_path / "a", surface="steel", tool="soft")
    other = tmp_path / f"{name}.txt"
    other.write_text(log.read_text().replace(",", sep))
    got = import_rtde(other, tmp_path / "b", surface="steel", tool="soft")
    np.testing.assert_array_equal(_frame(got.files[0]), _frame(want.files[0]))


def test_a_log_without_the_time_column_says_how_it_was_split(tmp_path: Path) -> None:
    log = write_rtde_csv(tmp_path / "v.csv", rename={"timestamp": "time"})
    with pytest.raises(MissingColumnError, match=r"no time column 'timestamp'; the header "
                       r"reads as 26 column\(s\) split on ','.*--map timestamp=COLUMN"):
        import_rtde(log, tmp_path / "o", surface="steel", tool="soft")


def test_robot_stream_replay_scales_the_fsr_column(tmp_path: Path) -> None:
    log = write_rtde_csv(tmp_path / "volts.csv", fsr="standard_analog_input0")
    raw = LogSource(log, fsr_column="standard_analog_input0")
    scaled = LogSource(log, fsr_column="standard_analog_input0", fsr_scale=250.0)
    assert raw.log.fsr is not None
    assert scaled.log.fsr is not None
    np.testing.assert_allclose(scaled.log.fsr, 250.0 * raw.log.fsr)
    app = typer.Typer()
    register(app)
    out = CliRunner().invoke(app, ["robot", "stream", "--help"], env={"COLUMNS": "80"}).output
    assert "--fsr-scale" in out

