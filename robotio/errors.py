"""Typed errors of the importers and the bridge: each names the topic or column and the time."""

from __future__ import annotations

from signals.errors import TipforceError


class RobotIOError(TipforceError, ValueError):
    """Bad robot data; the message says where (source, topic/column, time/row) and why."""

    def __init__(self, message: str, *, source: str | None = None, topic: str | None = None,
                 column: str | None = None, time_s: float | None = None,
                 row: int | None = None) -> None:
        where = ", ".join(part for part in (
            f"{source}" if source else "",
            f"topic {topic!r}" if topic else "",
            f"column {column!r}" if column else "",
            f"t = {time_s:.6f} s" if time_s is not None else "",
            f"row {row}" if row is not None else "",
        ) if part)
        super().__init__(f"{where}: {message}" if where else message)
        self.source, self.topic, self.column = source, topic, column
        self.time_s, self.row = time_s, row


class MissingTopicError(RobotIOError):
    """A topic the import needs is not in the bag."""


class MessageTypeError(RobotIOError):
    """A topic carries another message type than the one expected."""


class MissingColumnError(RobotIOError):
    """A log (RTDE, or a CSV of `import csv`) lacks a column the import needs."""


class ValueFormatError(RobotIOError):
    """A log's cell is not a finite number (or is empty)."""


class MappingError(RobotIOError):
    """A mapping file of `tipforce import csv` is malformed; ``key`` names the entry at fault."""

    def __init__(self, message: str, *, source: str, key: str | None = None) -> None:
        super().__init__(f"{key}: {message}" if key else message, source=source)
        self.key = key


class DatasetMismatchError(RobotIOError):
    """The output folder holds trials another import cannot join (another schema)."""


class StampError(RobotIOError):
    """Time stamps go backwards or repeat."""


class GapError(RobotIOError):
    """A stream stops for longer than a few sample periods (and gaps were not to be split)."""


class TooShortError(RobotIOError):
    """Too little continuous data to make a trial."""


class SourceUnavailableError(RobotIOError):
    """The live robot source cannot be used (library missing, robot unreachable)."""
