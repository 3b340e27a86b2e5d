"""Checks of uploaded support trials against the model version's signal schema.

The files are read by the one trial reader, ``signals.trial.decode_trial``: the columns
are the schema's (``t``, its input channels in order, its label), the sample rate is the
schema's, and a file whose metadata declares another schema or another context is
refused naming the difference. Every error names the file, and where it can the column
and the (0-based data) row, so a user can find the problem in a spreadsheet. For the
swab schema, unit heuristics catch the usual mix-ups (degrees for radians, newtons for
ADC counts); they are deliberately loose so that real recordings pass, and other
schemas, whose ranges this module cannot know, skip them.
"""

from __future__ import annotations

import math
import unicodedata
from dataclasses import dataclass
from pathlib import PurePath

import numpy as np
import pandas as pd

from app.errors import PayloadTooLargeError, UploadError
from app.serving.signature import is_fsr
from signals.schema import SignalSchema
from signals.swab import JOINT_POSITIONS, JOINT_VELOCITIES, LABEL, SWAB, WRENCH, file_layout
from signals.trial import Trial, TrialFormatError, context_of, decode_trial

ADC_MIN, ADC_MAX = -50.0, 4095.0  # widest FSR range accepted (12-bit; noise dips below 0)
NEWTON_LIKE_MAX = 50.0  # fractional labels all below this look like newtons, not counts
MAX_ABS_Q = 2 * math.pi + 0.1  # UR5e joints turn ±360°: larger means degrees
MAX_ABS_DQ = 2 * math.pi  # UR5e joint speed limit is π rad/s; beyond 2π looks like deg/s
MAX_ABS_FORCE = 500.0  # N; the wrist sensor's range is ±200 N on the UR5e
RATE_TOLERANCE = 0.02  # relative error of the median sample interval
JITTER_TOLERANCE = 0.5  # a single interval may deviate this much from the median
EXTRA_COLUMNS = 64  # beyond the format's columns: refused before decoding, not named one by one


@dataclass(frozen=True)
class CheckedTrial:
    """A parsed, validated support trial and the facts the job records about it."""

    filename: str
    trial: Trial
    n_rows: int
    n_labelled: int
    sample_rate_hz: float


def safe_filename(name: str | None) -> str:
    """Return the base name of an uploaded file (never a path), or raise UploadError."""
    base = PurePath((name or "").replace("\\", "/")).name
    if not base or base in (".", "..") or len(base) > 255 or "\x00" in base:
        raise UploadError(f"invalid upload file name {name!r}; give a plain name such as "
                          "trial_0001.parquet")
    # Control and format characters (U+202E, the right-to-left override, shows
    # "trial_‮tsv.parquet" reversed in a listing) have no place in a file name.
    hidden = [f"U+{ord(c):04X}" for c in base if unicodedata.category(c) in ("Cc", "Cf")]
    if hidden:
        raise UploadError(f"upload file name {name!r} contains control or format characters "
                          f"({', '.join(hidden[:3])}); give a plain name such as "
                          "trial_0001.parquet")
    return base


def _check_size(filename: str, rows: int, columns: int, schema: SignalSchema,
                max_rows: int | None, *, about: bool = False) -> None:
    """Refuse a file too large to decode, from its metadata or header (before decoding)."""
    if max_rows is not None and rows > max_rows:
        raise PayloadTooLargeError(
            f"file {filename!r}: {'about ' if about else ''}{rows} rows exceed the "
            f"limit of {max_rows} per trial", file=filename, rows=rows, limit=max_rows)
    expected = len(schema.feature_names) + 2  # t, the input channels, the label
    if columns > expected + EXTRA_COLUMNS:
        raise UploadError(f"file {filename!r}: {columns} columns; the trial format of schema "
                          f"{schema.name!r} "
                          f"has {expected} (t, its input channels and its label)",
                          file=filename, columns=columns)


def parse_trial(data: bytes, filename: str, schema: SignalSchema = SWAB, *,
                max_rows: int | None = None) -> Trial:
    """Parse CSV or Parquet bytes in the trial format of ``schema`` (metadata from Parquet).

    The one trial reader (``signals.trial.decode_trial``), with the label required and,
    with ``max_rows``, rows and columns checked from Parquet's footer or the CSV's header
    and line count before the file is decoded. A file whose metadata declares a signal
    schema must declare ``schema`` (the model version's): otherwise the error lists how
    the two differ.
    """
    schema = file_layout(schema)

    def check_size(rows: int, columns: int, *, about: bool) -> None:
        _check_size(filename, rows, columns, schema, max_rows, about=about)

    try:
        return decode_trial(data, filename, schema=schema, require_label=True,
                            check_size=check_size)
    except TrialFormatError as exc:
        raise UploadError(str(exc), file=exc.file or filename, column=exc.column,
                          row=exc.row) from exc


def _fail(message: str, filename: str, column: str | None = None,
          row: int | None = None) -> UploadError:
    where = ", ".join(p for p in (f"file {filename!r}", f"column {column!r}" if column else "",
                                  f"row {row}" if row is not None else "") if p)
    return UploadError(f"{where}: {message}", file=filename, column=column, row=row)


def _numeric(frame: pd.DataFrame, filename: str, schema: SignalSchema) -> None:
    for col in schema.columns:
        if not pd.api.types.is_numeric_dtype(frame[col]):
            values = pd.to_numeric(frame[col], errors="coerce")
            bad = int(np.flatnonzero(values.isna() & frame[col].notna())[0])
            raise _fail(f"value {frame[col].iloc[bad]!r} is not a number", filename, col, bad)


def _label_word(schema: SignalSchema) -> str:
    return "FSR" if is_fsr(schema) else repr(schema.label.name)


def _finite(frame: pd.DataFrame, filename: str, schema: SignalSchema) -> None:
    for col in ("t", *schema.feature_names):
        values = frame[col].to_numpy(dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise _fail(f"NaN or infinite value ({values[bad[0]]}); inputs must be finite",
                        filename, col, int(bad[0]))
    name = schema.label.name
    label = frame[name].to_numpy(dtype=np.float64)
    bad = np.flatnonzero(np.isinf(label))
    if bad.size:
        raise _fail(f"infinite {_label_word(schema)} value; leave unlabelled samples empty",
                    filename, name, int(bad[0]))


def _timing(t: np.ndarray, filename: str, rate_hz: float) -> float:
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        row = int(bad[0]) + 1
        raise _fail(f"time does not increase ({t[row - 1]} then {t[row]}); sort the samples "
                    "by t and drop duplicates", filename, "t", row)
    median = float(np.median(dt))
    measured = 1.0 / median
    if abs(measured - rate_hz) > RATE_TOLERANCE * rate_hz:
        raise _fail(f"sample rate from t is {measured:.1f} Hz but the model expects "
                    f"{rate_hz:g} Hz; resample the recording", filename, "t")
    jitter = np.flatnonzero(np.abs(dt - median) > JITTER_TOLERANCE * median)
    if jitter.size:
        row = int(jitter[0]) + 1
        raise _fail(f"irregular sampling: interval {dt[row - 1] * 1e3:.2f} ms against "
                    f"{median * 1e3:.2f} ms (dropped or repeated samples?)", filename, "t", row)
    return measured


def _units(frame: pd.DataFrame, filename: str, schema: SignalSchema) -> None:
    """The swab's unit heuristics (UR5e joint ranges, FSR counts), on the columns it has."""
    checks = ([(c, MAX_ABS_Q, "rad; the values look like degrees") for c in JOINT_POSITIONS]
              + [(c, MAX_ABS_DQ, "rad/s; the values look like deg/s") for c in JOINT_VELOCITIES]
              + [(c, MAX_ABS_FORCE, "N; the values look like another unit")
                 for c in WRENCH[:3]])
    for col, limit, hint in checks:
        if col not in schema.feature_names:  # a swab model trained without that group
            continue
        values = np.abs(frame[col].to_numpy(dtype=np.float64))
        bad = np.flatnonzero(values > limit)
        if bad.size:
            raise _fail(f"|value| {values[bad[0]]:.4g} exceeds {limit:.4g} {hint}", filename,
                        col, int(bad[0]))
    if not is_fsr(schema):
        return
    label = frame[LABEL].to_numpy(dtype=np.float64)
    bad = np.flatnonzero((label < ADC_MIN) | (label > ADC_MAX))
    if bad.size:
        raise _fail(f"FSR value {label[bad[0]]:.4g} is outside the ADC range "
                    f"[0, {ADC_MAX:g}] counts", filename, LABEL, int(bad[0]))
    finite = label[np.isfinite(label)]
    fractional = np.abs(finite - np.round(finite)) > 1e-6
    if finite.size and fractional.mean() > 0.5 and np.abs(finite).max() < NEWTON_LIKE_MAX:
        row = int(np.flatnonzero(np.isfinite(label))[int(np.argmax(fractional))])
        raise _fail("FSR values are small fractions (max "
                    f"{np.abs(finite).max():.3g}); the label must be ADC counts, not newtons",
                    filename, LABEL, row)


def check_trial(data: bytes, filename: str, *, window_t: int, sample_rate_hz: float,
                max_rows: int, surface: str | None = None, tool: str | None = None,
                schema: SignalSchema = SWAB,
                context: dict[str, str] | None = None) -> CheckedTrial:
    """Parse and validate one uploaded support trial; raise UploadError naming the problem.

    ``schema`` is the model version's; ``context`` (or the swab's ``surface`` and
    ``tool``) the regime the request names, which the file's metadata must not contradict.
    """
    filename = safe_filename(filename)
    schema = file_layout(schema)
    trial = parse_trial(data, filename, schema, max_rows=max_rows)
    frame = trial.frame
    if len(frame) > max_rows:
        raise PayloadTooLargeError(
            f"file {filename!r}: {len(frame)} rows exceed the limit of {max_rows} per trial",
            file=filename, rows=len(frame), limit=max_rows)
    if len(frame) < window_t:
        raise _fail(f"{len(frame)} samples is shorter than the model's window T={window_t}",
                    filename)
    _numeric(frame, filename, schema)
    _finite(frame, filename, schema)
    rate = _timing(frame["t"].to_numpy(dtype=np.float64), filename, sample_rate_hz)
    if schema.name == SWAB.name:
        _units(frame, filename, schema)
    label = schema.label.name
    labelled = int(frame[label].notna().sum())
    if labelled == 0:
        raise _fail(f"no labelled samples: support trials need the {_label_word(schema)} "
                    "label", filename, label)
    wanted = dict(context or {})
    wanted.update({k: v for k, v in (("surface", surface), ("tool", tool)) if v is not None})
    found = context_of(trial.meta, schema)
    for key, value in wanted.items():
        if found.get(key) not in (None, "", value):
            raise _fail(f"the file's metadata says {key} {found[key]!r}, but the request says "
                        f"{value!r}", filename)
    return CheckedTrial(filename=filename, trial=trial, n_rows=len(frame),
                        n_labelled=labelled, sample_rate_hz=rate)
