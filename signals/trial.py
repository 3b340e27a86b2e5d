"""The trial format: one row per sample, metadata beside the samples, columns by schema.

Other tools and users depend on this layout, so it is kept exactly:

* columns in order ``t``, the schema's input channels, the label; for the built-in swab
  schema ``t, q1..q6, dq1..dq6, tau1..tau6, fx, fy, fz, mx, my, mz, fsr``; the label may
  be absent or empty at deployment;
* extra ground-truth columns start with ``gt_`` and are never model inputs;
* metadata (context labels, trial id, seed, source, parameters) lives in the Parquet
  key-value metadata under the key ``tipforce``, or for CSV in a sidecar ``<name>.json``.
  A trial of another schema than the swab's carries it in ``meta["signal_schema"]`` and its
  regime in ``meta["context"]``; a trial without them is a swab trial (``surface``/``tool``).
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from signals.schema import GT_PREFIX, SignalSchema
from signals.swab import SWAB
from signals.trial_checks import (
    SCHEMA_META,
    TrialFormatError,
    check_columns,
    check_same_schema,
    declared_schema,
)

METADATA_KEY = b"tipforce"
CONTEXT_META = "context"

Format = Literal["parquet", "csv"]
__all__ = ["CONTEXT_META", "METADATA_KEY", "SCHEMA_META", "Format", "SizeCheck", "Trial",
           "TrialFormatError", "check_columns", "check_same_schema", "context_of",
           "decode_trial", "read_trial", "schema_of", "sidecar_path", "write_trial"]


def schema_of(meta: Mapping[str, Any]) -> SignalSchema:
    """Return the schema a trial's metadata declares (the swab schema when none)."""
    doc = meta.get(SCHEMA_META)
    if doc is None:
        return SWAB
    return SignalSchema.from_dict(doc)


def context_of(meta: Mapping[str, Any], schema: SignalSchema | None = None) -> dict[str, str]:
    """Return a trial's context labels: ``meta["context"]``, or surface and tool (swab).

    Labels the metadata lacks are left out; ``schema.context`` checks completeness.
    """
    schema = schema or schema_of(meta)
    ctx = meta.get(CONTEXT_META)
    if isinstance(ctx, Mapping):
        return {str(k): str(v) for k, v in ctx.items()}
    return {k: str(meta[k]) for k in schema.context_labels if meta.get(k) not in (None, "")}


@dataclass
class Trial:
    """One recorded or simulated trial: the samples and their metadata."""

    frame: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def schema(self) -> SignalSchema:
        """Return the trial's signal schema (from its metadata; swab when it declares none)."""
        return schema_of(self.meta)

    @property
    def context(self) -> dict[str, str]:
        """Return the context labels of the trial's regime (possibly incomplete)."""
        return context_of(self.meta)

    @property
    def surface(self) -> str:
        return str(self.meta.get("surface", ""))

    @property
    def tool(self) -> str:
        return str(self.meta.get("tool", ""))

    @property
    def label_name(self) -> str:
        """Return the name of the label column."""
        return self.schema.label.name

    @property
    def has_label(self) -> bool:
        name = self.label_name
        return name in self.frame.columns and bool(self.frame[name].notna().any())

    def features(self) -> np.ndarray:
        """Return the schema's model inputs as a float32 array of shape (N, F)."""
        return self.frame.loc[:, list(self.schema.feature_names)].to_numpy(dtype=np.float32)

    def label(self) -> np.ndarray:
        """Return the label in the schema's unit, shape (N,)."""
        name = self.label_name
        if name not in self.frame.columns:
            raise TrialFormatError(f"trial has no label ({name!r})", column=name)
        return self.frame[name].to_numpy(dtype=np.float32)

    def ground_truth(self) -> pd.DataFrame:
        """Return the ``gt_`` columns (never model inputs)."""
        return self.frame.loc[:, [c for c in self.frame.columns if c.startswith(GT_PREFIX)]]


def sidecar_path(path: Path) -> Path:
    """Return the JSON sidecar path that carries a CSV trial's metadata."""
    return path.with_suffix(".json")


def _ordered(frame: pd.DataFrame, schema: SignalSchema) -> pd.DataFrame:
    fixed = [c for c in schema.columns if c in frame.columns]
    extra = [c for c in frame.columns if c not in schema.columns]
    return frame.loc[:, fixed + extra]


def write_trial(trial: Trial, path: str | Path, fmt: Format | None = None) -> Path:
    """Write a trial as Parquet (metadata inside) or CSV (metadata in a sidecar)."""
    path = Path(path)
    fmt = fmt or ("csv" if path.suffix == ".csv" else "parquet")
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = _ordered(trial.frame, trial.schema)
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


def read_trial(path: str | Path, *, schema: SignalSchema | None = None) -> Trial:
    """Read a Parquet or CSV trial file (with its metadata) and check its columns.

    The columns are checked against the schema the file declares; ``schema`` (a model's)
    must then be the same, or TrialFormatError names the differences. A file that
    declares no schema is read with ``schema`` (default: the swab's).
    """
    path = Path(path)
    if not path.exists():
        raise TrialFormatError("no such file", file=str(path))
    side = sidecar_path(path)
    meta = (json.loads(side.read_text()) if path.suffix == ".csv" and side.exists()
            else None)
    return decode_trial(path.read_bytes(), path.name, schema=schema, meta=meta)


class SizeCheck(Protocol):
    """Refuses a file too large to decode, from its footer or header (before decoding)."""

    def __call__(self, rows: int, columns: int, *, about: bool) -> None:
        """Raise if ``rows`` (about that many, for a CSV) or ``columns`` are too many."""


def decode_trial(data: bytes, name: str, *, schema: SignalSchema | None = None,
                 meta: dict[str, Any] | None = None, require_label: bool = False,
                 check_size: SizeCheck | None = None) -> Trial:
    """Decode a trial file's bytes (``name``'s extension: .parquet or .csv); the one reader.

    A Parquet file carries its metadata; a CSV's comes in ``meta`` (its sidecar).
    ``check_size`` sees the rows and columns from Parquet's footer or the CSV's header and
    line count before the file is decoded, so a small file of many rows costs no frame.
    Every problem is a TrialFormatError naming the file (and the column where it can).
    """
    suffix = Path(name).suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise TrialFormatError(f"unsupported extension {suffix!r}; expected .parquet or .csv",
                               file=name)
    if not data:
        raise TrialFormatError("file is empty", file=name)
    if suffix == ".parquet":
        meta, frame = _decode_parquet(data, name, check_size)
    else:
        frame = _decode_csv(data, name, check_size)
    meta = dict(meta or {})
    declared = declared_schema(meta, name)
    if schema is not None and declared is not None:
        check_same_schema(schema, declared, name=name)
    if schema is not None and declared is None and schema != SWAB:
        meta[SCHEMA_META] = schema.to_dict()
    check_columns(frame, schema=declared or schema or SWAB, name=name,
                  require_label=require_label)
    return Trial(frame=frame, meta=meta)


def _decode_parquet(data: bytes, name: str, check_size: SizeCheck | None
                    ) -> tuple[dict[str, Any], pd.DataFrame]:
    try:
        if check_size is not None:
            footer = pq.ParquetFile(io.BytesIO(data)).metadata
            check_size(footer.num_rows, footer.num_columns, about=False)
        table = pq.read_table(io.BytesIO(data))
    except (pa.ArrowException, OSError, ValueError) as exc:
        if isinstance(exc, TrialFormatError):
            raise
        raise TrialFormatError(f"not a readable Parquet file ({exc})", file=name) from exc
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    meta: dict[str, Any] = {}
    if raw:
        try:
            doc = json.loads(raw)
        except ValueError as exc:
            raise TrialFormatError("the Parquet 'tipforce' metadata is not JSON",
                                   file=name) from exc
        meta = doc if isinstance(doc, dict) else {}
    return meta, table.to_pandas()


def _decode_csv(data: bytes, name: str, check_size: SizeCheck | None) -> pd.DataFrame:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TrialFormatError(f"not UTF-8 text (byte {exc.start} is invalid); save the CSV "
                               "as UTF-8", file=name) from exc
    if check_size is not None:
        header, _, _ = text.partition("\n")
        check_size(max(0, text.count("\n") - 1), header.count(",") + 1, about=True)
    try:
        return pd.read_csv(io.StringIO(text))
    except pd.errors.EmptyDataError as exc:
        raise TrialFormatError("file is empty", file=name) from exc
    except (pd.errors.ParserError, ValueError) as exc:
        raise TrialFormatError(f"not a readable CSV file ({exc})", file=name) from exc


def _json_default(obj: object) -> object:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Mapping):
        return dict(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
