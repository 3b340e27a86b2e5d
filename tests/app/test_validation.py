"""Upload validation: each bad input gets an error naming file, column and row."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest

from app.errors import PayloadTooLargeError, UploadError
from app.validation import check_trial, safe_filename
from tests.app.builders import trial, trial_bytes

T = 64


def csv_of(frame: pd.DataFrame) -> bytes:
    return frame.to_csv(index=False, lineterminator="\n").encode()


def good() -> pd.DataFrame:
    return trial(3).frame.copy()


def check(data: bytes, name: str = "a.csv", **kw: object):  # type: ignore[no-untyped-def]
    args: dict[str, object] = {"window_t": T, "sample_rate_hz": 300.0, "max_rows": 10_000}
    args.update(kw)
    return check_trial(data, name, **args)  # type: ignore[arg-type]


def test_good_csv_and_parquet_pass() -> None:
    ok = check(trial_bytes(trial(3), "csv"))
    assert ok.n_rows == 600
    assert ok.sample_rate_hz == pytest.approx(300.0)
    assert check(trial_bytes(trial(3)), "b.parquet", surface="composite").n_labelled == 600


def _set(col: str, row: int, value: object) -> Callable[[pd.DataFrame], pd.DataFrame]:
    def edit(f: pd.DataFrame) -> pd.DataFrame:
        f[col] = f[col].astype(object) if isinstance(value, str) else f[col]
        f.loc[row, col] = value
        return f
    return edit


CASES: list[tuple[str, Callable[[pd.DataFrame], pd.DataFrame], str | None, int | None, str]] = [
    ("missing column", lambda f: f.drop(columns=["dq3"]), "dq3", None, "missing"),
    ("misordered", lambda f: f[["t", "q2", "q1", *f.columns[3:]]], "q2", None, "expected"),
    ("extra column", lambda f: f.assign(bogus=1.0), "bogus", None, "unexpected"),
    ("no label", lambda f: f.drop(columns=["fsr"]), "fsr", None, "label"),
    ("nan input", _set("tau2", 17, np.nan), "tau2", 17, "NaN"),
    ("inf input", _set("fx", 9, np.inf), "fx", 9, "infinite"),
    ("inf label", _set("fsr", 4, np.inf), "fsr", 4, "infinite"),
    ("text value", _set("q4", 12, "abc"), "q4", 12, "not a number"),
    ("degrees", lambda f: f.assign(q1=np.degrees(f["q1"]) + 400), "q1", 0, "degrees"),
    ("deg/s", _set("dq2", 30, 90.0), "dq2", 30, "deg/s"),
    ("adc range", _set("fsr", 40, 99999.0), "fsr", 40, "ADC range"),
    ("newtons", lambda f: f.assign(fsr=f["fsr"] / 120.0 + 0.013), "fsr", None, "newtons"),
    ("t decreasing", _set("t", 100, 0.0), "t", 100, "does not increase"),
    ("wrong rate", lambda f: f.assign(t=f["t"] * 3), "t", None, "100.0 Hz"),
    ("gap", lambda f: f.drop(index=range(200, 203)).reset_index(drop=True), "t", 200,
     "irregular"),
    ("too short", lambda f: f.iloc[: T - 1], None, None, "shorter than the model's window"),
    ("unlabelled", lambda f: f.assign(fsr=np.nan), "fsr", None, "no labelled"),
]


@pytest.mark.parametrize(("case", "edit", "column", "row", "fragment"), CASES,
                         ids=[c[0] for c in CASES])
def test_bad_trials_name_file_column_and_row(
        case: str, edit: Callable[[pd.DataFrame], pd.DataFrame], column: str | None,
        row: int | None, fragment: str) -> None:
    with pytest.raises(UploadError) as info:
        check(csv_of(edit(good())), "bad.csv")
    err = info.value
    assert fragment in err.message, err.message
    assert "bad.csv" in err.message
    if column is not None:
        assert err.details.get("column") == column, err.details
    if row is not None:
        assert err.details.get("row") == row, err.details


def test_empty_non_utf8_and_unknown_extension() -> None:
    with pytest.raises(UploadError, match="empty"):
        check(b"")
    with pytest.raises(UploadError, match="UTF-8"):
        check(b"t,q1\n\xff\xfe,1\n")
    with pytest.raises(UploadError, match="unsupported extension"):
        check(b"x", "a.xlsx")
    with pytest.raises(UploadError, match="Parquet"):
        check(b"not parquet", "a.parquet")


def test_rows_limit_and_metadata_mismatch() -> None:
    with pytest.raises(PayloadTooLargeError):
        check(trial_bytes(trial(3), "csv"), max_rows=100)
    with pytest.raises(UploadError, match="metadata says surface 'composite'"):
        check(trial_bytes(trial(3)), "a.parquet", surface="steel")


@pytest.mark.parametrize("name", ["../../etc/passwd.csv", "..\\evil.csv", "/abs/x.csv"])
def test_paths_in_file_names_are_reduced_to_the_base_name(name: str) -> None:
    assert "/" not in safe_filename(name)
    assert "\\" not in safe_filename(name)
    with pytest.raises(UploadError):
        safe_filename("..")
