"""What a trial file must hold: its error type, its declared schema, its columns in order.

Split from ``signals.trial`` (which re-exports every name here): the checks the one trial
reader and the writers of other formats (``physics.trial``, ``robotio``) run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from signals.errors import TipforceError
from signals.schema import GT_PREFIX, SchemaError, SignalSchema
from signals.swab import SWAB

SCHEMA_META = "signal_schema"  # the metadata key of a trial's schema (not the swab's)


class TrialFormatError(TipforceError, ValueError):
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



def declared_schema(meta: Mapping[str, Any], name: str) -> SignalSchema | None:
    """Return the schema a trial's metadata declares (None: none declared, the swab's)."""
    if SCHEMA_META not in meta:
        return None
    try:
        return SignalSchema.from_dict(meta[SCHEMA_META])
    except SchemaError as exc:
        raise TrialFormatError(f"its signal schema is malformed: {exc}", file=name) from exc


def check_same_schema(expected: SignalSchema, got: SignalSchema, *, name: str | None = None
                      ) -> None:
    """Raise TrialFormatError listing how a trial's schema differs from the expected one."""
    diff = expected.differences(got)
    if diff:
        raise TrialFormatError(f"signal schema {got.name!r} does not match {expected.name!r}: "
                               + "; ".join(diff), file=name)


def check_columns(frame: pd.DataFrame, *, name: str | None = None,
                  require_label: bool = False, schema: SignalSchema = SWAB) -> None:
    """Raise TrialFormatError unless the leading columns are exactly the schema's."""
    cols = list(frame.columns)
    label = schema.label.name
    expected = list(schema.columns[:-1])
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
    if rest and rest[0] == label:
        rest = rest[1:]
    elif require_label:
        raise TrialFormatError("missing label column", file=name, column=label)
    unknown = [c for c in rest if not c.startswith(GT_PREFIX)]
    if unknown:
        raise TrialFormatError(
            f"unexpected column(s) {unknown}; extra columns must start with {GT_PREFIX!r}",
            file=name, column=unknown[0])
