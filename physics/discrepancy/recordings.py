"""Read recordings for the lumped nominal: any CSV with a header, or a trial file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from physics.discrepancy.problem import DiagnosisError, Recording


def _time(frame: pd.DataFrame, name: str, time_col: str | None, rate: float | None
          ) -> np.ndarray:
    if time_col and rate:
        raise DiagnosisError("give either --time COLUMN or --rate HZ, not both")
    if rate:
        return np.arange(len(frame)) / float(rate)
    for col in ([time_col] if time_col else ["t", "t_s", "time", "time_s"]):
        if col in frame.columns:
            t = frame[col].to_numpy(dtype=np.float64)
            if np.any(np.diff(t) <= 0):
                raise DiagnosisError(f"{name}: time column {col!r} is not increasing")
            return t
    if time_col:
        raise DiagnosisError(f"{name}: no time column {time_col!r}; columns: {list(frame.columns)}")
    raise DiagnosisError(f"{name}: no time column (t, t_s, time); pass --time COLUMN or --rate HZ")


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a CSV or Parquet file into a frame, with an error that names the file."""
    path = Path(path)
    if not path.exists():
        raise DiagnosisError(f"{path}: no such file")
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    try:
        return pd.read_csv(path)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise DiagnosisError(f"{path}: not a CSV with a header ({exc})") from exc


def load_lumped(path: str | Path, *, measured: str, motion: str, time_col: str | None = None,
                rate: float | None = None) -> Recording:
    """Read one recording for the lumped nominal: measured and motion columns and time."""
    path = Path(path)
    frame = read_table(path)
    for role, col in (("--measured", measured), ("--motion", motion)):
        if col not in frame.columns:
            raise DiagnosisError(
                f"{path.name}: {role} column {col!r} not found; columns: {list(frame.columns)}")
    frame = frame.dropna(subset=[measured, motion])
    t = _time(frame, path.name, time_col, rate)
    numeric = {c: frame[c].to_numpy(dtype=np.float64) for c in frame.columns
               if pd.api.types.is_numeric_dtype(frame[c])}
    return Recording(name=path.name, t=t, y=numeric[measured], x=numeric[motion], columns=numeric)
