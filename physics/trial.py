"""The trial format: one row per 300 Hz sample, metadata beside the samples.

Other tools and users depend on this layout, so it is kept exactly:

* columns in order ``t, q1..q6, dq1..dq6, tau1..tau6, fx, fy, fz, mx, my, mz, fsr``;
  ``fsr`` (ADC counts) may be absent or empty at deployment;
* extra ground-truth columns start with ``gt_`` and are never model inputs;
* metadata (surface, tool, trial id, seed, simulator version, parameters) lives in the
  Parquet key-value metadata under the key ``tipforce``, or for CSV in a sidecar
  ``<name>.json``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

SAMPLE_RATE_HZ = 300.0
ADC_PER_NEWTON = 120.0  # nominal, inside the calibrated 0-5 N range (paper)

JOINT_POSITIONS = tuple(f"q{i}" for i in range(1, 7))
JOINT_VELOCITIES = tuple(f"dq{i}" for i in range(1, 7))
JOINT_TORQUES = tuple(f"tau{i}" for i in range(1, 7))
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
#: The 24 model inputs, in order.
FEATURES: tuple[str, ...] = JOINT_POSITIONS + JOINT_VELOCITIES + JOINT_TORQUES + WRENCH
LABEL = "fsr"
#: The fixed leading columns of every trial file, in order.
COLUMNS: tuple[str, ...] = ("t", *FEATURES, LABEL)
GT_PREFIX = "gt_"
#: Units of each fixed column, for metadata and docs.
UNITS: dict[str, str] = {
    "t": "s",
    **{c: "rad" for c in JOINT_POSITIONS},
    **{c: "rad/s" for c in JOINT_VELOCITIES},
    **{c: "N·m" for c in JOINT_TORQUES},
    **{c: "N" for c in WRENCH[:3]},
    **{c: "N·m" for c in WRENCH[3:]},
    LABEL: "ADC counts",
}
FEATURE_GROUPS: dict[str, tuple[str, ...]] = {
    "position": JOINT_POSITIONS,
    "velocity": JOINT_VELOCITIES,
    "torque": JOINT_TORQUES,
    "ft": WRENCH,
}

SURFACES = ("wood", "steel", "composite")
TOOLS = ("standard", "hard", "soft")
BASELINE = ("wood", "standard")
METADATA_KEY = b"tipforce"

Format = Literal["parquet", "csv"]


class TrialFormatError(ValueError):
    """A trial file does not follow the trial format; the message says where and how."""

    def __init__(self, message: str, *, file: str | None = None, column: str | None = None,
                 row: int | None = None) -> None:
        where = ", ".join(
            part for part in (
                f"file {file!r}" if file else "",
                f"column {column!r}" if column else "",
                f"row {row}" if row is not None else "",
            ) if part
        )
        super().__init__(f"{where}: {message}" if where else message)
        self.file, self.column, self.row = file, column, row


def regime_name(surface: str, tool: str) -> str:
    """Return the dataset folder name of a regime, e.g. ``wood__standard``."""
    return f"{surface}__{tool}"


def check_regime(surface: str, tool: str) -> None:
    """Raise ValueError naming the valid choices if surface or tool is unknown."""
    if surface not in SURFACES:
        raise ValueError(f"unknown surface {surface!r}; expected one of {', '.join(SURFACES)}")
    if tool not in TOOLS:
        raise ValueError(f"unknown tool {tool!r}; expected one of {', '.join(TOOLS)}")


@dataclass
class Trial:
    """One recorded or simulated trial: the samples and their metadata."""

    frame: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def surface(self) -> str:
        return str(self.meta.get("surface", ""))

    @property
    def tool(self) -> str:
        return str(self.meta.get("tool", ""))

    @property
    def has_label(self) -> bool:
        return LABEL in self.frame.columns and bool(self.frame[LABEL].notna().any())

    def features(self) -> np.ndarray:
        """Return the 24 model inputs as a float32 array of shape (N, 24)."""
        return self.frame.loc[:, list(FEATURES)].to_numpy(dtype=np.float32)

    def label(self) -> np.ndarray:
        """Return the FSR label in ADC counts, shape (N,)."""
        if LABEL not in self.frame.columns:
            raise TrialFormatError("trial has no FSR label", column=LABEL)
        return self.frame[LABEL].to_numpy(dtype=np.float32)

    def ground_truth(self) -> pd.DataFrame:
        """Return the ``gt_`` columns (never model inputs)."""
        return self.frame.loc[:, [c for c in self.frame.columns if c.startswith(GT_PREFIX)]]


def sidecar_path(path: Path) -> Path:
    """Return the JSON sidecar path that carries a CSV trial's metadata."""
    return path.with_suffix(".json")


def _ordered(frame: pd.DataFrame) -> pd.DataFrame:
    fixed = [c for c in COLUMNS if c in frame.columns]
    extra = [c for c in frame.columns if c not in COLUMNS]
    return frame.loc[:, fixed + extra]


def write_trial(trial: Trial, path: str | Path, fmt: Format | None = None) -> Path:
    """Write a trial as Parquet (metadata inside) or CSV (metadata in a sidecar)."""
    path = Path(path)
    fmt = fmt or ("csv" if path.suffix == ".csv" else "parquet")
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = _ordered(trial.frame)
    meta_json = json.dumps(trial.meta, sort_keys=True, default=_json_default)
    if fmt == "parquet":
        table = pa.Table.from_pandas(frame, preserve_index=False)
        table = table.replace_schema_metadata({METADATA_KEY: meta_json.encode()})
        # Fixed writer settings so the same trial gives the same bytes.
        pq.write_table(table, path, compression="zstd", write_statistics=False)
    elif fmt == "csv":
        frame.to_csv(path, index=False, float_format="%.9g", lineterminator="\n")
        sidecar_path(path).write_text(meta_json + "\n")
    else:
        raise ValueError(f"unknown format {fmt!r}; expected 'parquet' or 'csv'")
    return path


def read_trial(path: str | Path) -> Trial:
    """Read a Parquet or CSV trial file (with its metadata) and check its columns."""
    path = Path(path)
    if not path.exists():
        raise TrialFormatError("no such file", file=str(path))
    if path.suffix == ".parquet":
        table = pq.read_table(path)
        raw = (table.schema.metadata or {}).get(METADATA_KEY)
        meta = json.loads(raw) if raw else {}
        frame = table.to_pandas()
    elif path.suffix == ".csv":
        try:
            frame = pd.read_csv(path)
        except UnicodeDecodeError as exc:
            raise TrialFormatError(f"not UTF-8 text ({exc.reason})", file=path.name) from exc
        except pd.errors.EmptyDataError as exc:
            raise TrialFormatError("file is empty", file=path.name) from exc
        side = sidecar_path(path)
        meta = json.loads(side.read_text()) if side.exists() else {}
    else:
        raise TrialFormatError(
            f"unsupported extension {path.suffix!r}; expected .parquet or .csv", file=path.name
        )
    check_columns(frame, name=path.name)
    return Trial(frame=frame, meta=meta)


def check_columns(frame: pd.DataFrame, *, name: str | None = None,
                  require_label: bool = False) -> None:
    """Raise TrialFormatError unless the leading columns are exactly the trial format's."""
    cols = list(frame.columns)
    expected = list(COLUMNS[:-1])
    got = cols[: len(expected)]
    if got != expected:
        missing = [c for c in expected if c not in cols]
        if missing:
            raise TrialFormatError(
                f"missing column(s) {missing}; expected leading columns {expected}", file=name,
                column=missing[0])
        first_bad = next(i for i, (a, b) in enumerate(zip(got, expected, strict=False)) if a != b)
        raise TrialFormatError(
            f"column {first_bad + 1} is {got[first_bad]!r}, expected {expected[first_bad]!r} "
            f"(columns must be in the order {expected})", file=name, column=got[first_bad])
    rest = cols[len(expected):]
    if rest and rest[0] == LABEL:
        rest = rest[1:]
    elif require_label:
        raise TrialFormatError("missing label column", file=name, column=LABEL)
    unknown = [c for c in rest if not c.startswith(GT_PREFIX)]
    if unknown:
        raise TrialFormatError(
            f"unexpected column(s) {unknown}; extra columns must start with {GT_PREFIX!r}",
            file=name, column=unknown[0])


def _json_default(obj: object) -> object:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Mapping):
        return dict(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
