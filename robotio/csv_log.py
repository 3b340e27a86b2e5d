"""Read one CSV log as a mapping file lays it out: time stamps and converted columns.

Errors name the CSV file, the column and the row: a missing column (with the file's
columns), a cell that is not a finite number (its text, data row and line of the file),
time stamps that do not increase, a file with too few rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from robotio.csv_spec import CsvMapping, FileSpec, Source
from robotio.errors import (
    MissingColumnError,
    RobotIOError,
    StampError,
    TooShortError,
    ValueFormatError,
)
from robotio.resample import Series

#: At most this many of the file's columns are listed in a missing-column message.
SHOWN_COLUMNS = 40
DELIMITERS = ",;\t|"


@dataclass(frozen=True)
class CsvLog:
    """A CSV log read through a mapping: stamps (s) and the trial columns, one row per line."""

    path: Path
    t: np.ndarray  # (n,) seconds
    values: np.ndarray  # (n, k) in the schema's units
    columns: tuple[str, ...]  # trial column names of ``values`` (inputs, label, gt_)
    time_column: str | None

    @property
    def rows(self) -> int:
        """Return the number of data rows read."""
        return len(self.t)

    def series(self) -> Series:
        """Return the log as one stream for ``robotio.resample.align``."""
        return Series("log", self.t, self.values, self.columns,
                      stamp_column=self.time_column or "row")


def _read_options(spec: FileSpec) -> dict[str, Any]:
    return {"sep": spec.delimiter, "comment": spec.comment, "decimal": spec.decimal,
            "skiprows": spec.skip_rows, "skipinitialspace": True, "encoding": "utf-8-sig",
            "engine": "c"}


def _header(path: Path, spec: FileSpec) -> list[str]:
    try:
        head = pd.read_csv(path, nrows=0, **_read_options(spec))
    except pd.errors.EmptyDataError as exc:
        raise RobotIOError("the file is empty (no header line of column names)",
                           source=str(path)) from exc
    except UnicodeDecodeError as exc:
        raise RobotIOError(f"not UTF-8 text ({exc.reason})", source=str(path)) from exc
    except pd.errors.ParserError as exc:
        raise RobotIOError(f"not a readable CSV file ({exc})", source=str(path)) from exc
    return [str(c).strip() for c in head.columns]


def _check_columns(path: Path, header: list[str], mapping: CsvMapping) -> None:
    wanted = [(mapping.file.time.column, "file.time")] if mapping.file.time.column else []
    wanted += [(s.column, s.key) for s in mapping.sources if s.column]
    for column, key in wanted:
        if column in header:
            continue
        shown = ", ".join(header[:SHOWN_COLUMNS]) + (" …" if len(header) > SHOWN_COLUMNS
                                                     else "")
        hint = ""
        if len(header) == 1 and any(d in header[0] for d in DELIMITERS):
            hint = (f"; the header reads as one column: is [file] delimiter "
                    f"{mapping.file.delimiter!r} right?")
        raise MissingColumnError(f"no such column (wanted by {key} of {mapping.path}); the "
                                 f"file's columns: {shown}{hint}", source=str(path),
                                 column=column)


def _line_of(path: Path, spec: FileSpec, row: int) -> int | None:
    """Return the file line (1-based) of data row ``row`` (0-based), as pandas counts rows."""
    seen_header = False
    data = -1
    with path.open(encoding="utf-8-sig", errors="replace") as fh:
        for number, line in enumerate(fh, start=1):
            if number <= spec.skip_rows:
                continue
            body = line.split(spec.comment, 1)[0] if spec.comment else line
            if not body.strip():
                continue
            if not seen_header:
                seen_header = True
                continue
            data += 1
            if data == row:
                return number
    return None


def _numbers(path: Path, frame: pd.DataFrame, column: str, spec: FileSpec) -> np.ndarray:
    cells = frame[column]
    if pd.api.types.is_numeric_dtype(cells.dtype):
        values = cells.to_numpy(dtype=np.float64)
    else:
        # A column with one bad cell is read as text: parse it here, decimal mark included.
        text = cells.astype(str).str.strip()
        if spec.decimal != ".":
            text = text.str.replace(spec.decimal, ".", regex=False)
        values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        cell = str(cells.iloc[i]).strip()
        what = "is empty" if not cell else f"{cell!r} is not a finite number"
        line = _line_of(path, spec, i)
        raise ValueFormatError(f"the value {what}" + (f" (line {line} of the file)" if line
                                                      else ""),
                               source=str(path), column=column, row=i + 1)
    return values


def _check_time(path: Path, t: np.ndarray, column: str, spec: FileSpec) -> None:
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0)
    if back.size:
        i = int(back[0]) + 1
        kind = "repeats" if steps[i - 1] == 0 else "goes back"
        line = _line_of(path, spec, i)
        raise StampError(f"time {kind}: {t[i]:.6f} s after {t[i - 1]:.6f} s"
                         + (f" (line {line} of the file)" if line else "")
                         + "; time stamps must increase strictly (check [file] time's column "
                           "and scale)", source=str(path), column=column, row=i + 1)


def read_log(path: Path, mapping: CsvMapping) -> CsvLog:
    """Read one CSV log through ``mapping``; raise a RobotIOError naming column and row."""
    if not path.is_file():
        raise RobotIOError("no such file", source=str(path))
    spec = mapping.file
    header = _header(path, spec)
    _check_columns(path, header, mapping)
    tcol = spec.time.column
    usecols = list(dict.fromkeys([*([tcol] if tcol else []),
                                  *(s.column for s in mapping.sources if s.column)]))
    try:
        # na_filter off: an empty cell or "NaN" stays text, so the error can quote it.
        frame = pd.read_csv(path, usecols=lambda c: str(c).strip() in usecols,
                            na_filter=False, **_read_options(spec))
    except pd.errors.ParserError as exc:
        raise RobotIOError(f"not a readable CSV file ({exc})", source=str(path)) from exc
    frame.columns = [str(c).strip() for c in frame.columns]
    if len(frame) < 2:
        raise TooShortError(f"{len(frame)} data row(s); a trial needs at least 2",
                            source=str(path))
    if tcol:
        t = _numbers(path, frame, tcol, spec) * spec.time.scale + spec.time.offset
        _check_time(path, t, tcol, spec)
    else:
        assert spec.time.rate_hz is not None  # read_mapping gives a column or a rate
        t = np.arange(len(frame)) / spec.time.rate_hz
    values = np.column_stack([_converted(path, frame, s, spec) for s in mapping.sources])
    return CsvLog(path=path, t=t, values=values,
                  columns=tuple(s.name for s in mapping.sources), time_column=tcol)


def _converted(path: Path, frame: pd.DataFrame, source: Source, spec: FileSpec) -> np.ndarray:
    assert source.column is not None  # mapping.sources holds only recorded columns
    out: np.ndarray = _numbers(path, frame, source.column, spec) * source.scale + source.offset
    return out
