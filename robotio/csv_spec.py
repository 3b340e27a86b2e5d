"""A parsed mapping file of `tipforce import csv`: the schema, the file layout, the sources.

What ``robotio.csv_mapping.read_mapping`` returns and ``robotio.csv_log`` reads logs with;
the TOML format and its checks are in ``robotio.csv_mapping``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from signals.schema import SignalSchema


@dataclass(frozen=True)
class Source:
    """One output column: the CSV column it is read from and its linear conversion."""

    name: str  # the trial column (``gt_`` included for ground truth)
    column: str | None  # None: a label declared but not recorded
    key: str  # the mapping entry, for messages (``channel 3``)
    scale: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class TimeSpec:
    """Where the time stamps come from: a column (seconds = raw * scale + offset) or a rate."""

    column: str | None
    scale: float = 1.0
    offset: float = 0.0
    rate_hz: float | None = None  # logs without stamps: row k at k / rate_hz


@dataclass(frozen=True)
class FileSpec:
    """How the CSV files are laid out."""

    time: TimeSpec
    delimiter: str = ","
    comment: str | None = None
    decimal: str = "."
    skip_rows: int = 0


@dataclass(frozen=True)
class CsvMapping:
    """A parsed mapping file: the schema, the file layout, and every column's source."""

    path: Path
    schema: SignalSchema
    file: FileSpec
    channels: tuple[Source, ...]
    label: Source | None  # None when the logs carry no label column
    gt: tuple[Source, ...] = ()
    context: dict[str, str] = field(default_factory=dict)
    sha256: str = ""

    @property
    def sources(self) -> tuple[Source, ...]:
        """Return every column to read: the inputs, the label (if recorded), the gt columns."""
        label = (self.label,) if self.label is not None and self.label.column else ()
        return (*self.channels, *label, *self.gt)

    def to_meta(self) -> dict[str, Any]:
        """Return where each trial column came from, for a trial's metadata."""
        return {s.name: {"column": s.column, "scale": s.scale, "offset": s.offset}
                for s in self.sources}
