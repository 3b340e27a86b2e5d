"""The mapping file of `tipforce import csv`: a signal schema and where each channel comes from.

A TOML file (read with the standard library's ``tomllib``) with these tables::

    [schema]    name, sample_rate_hz (the model rate), context_labels, description?
    [file]      delimiter? (","), comment?, decimal? ("."), skip_rows? (0),
                time = { column, scale? (1), offset? (0) }  or  time = { rate_hz }
    [[channel]] name, column, unit, group?, description?, scale? (1), offset? (0)
    [label]     name, unit, column? (none: unlabelled logs), description?, scale?, offset?
    [[gt]]      name, column, unit?, description?, scale?, offset?  → column ``gt_<name>``
    [context]   default context labels (``--context`` overrides them)

Every value read is ``raw * scale + offset``; time is in seconds after its scale and offset.
Errors are MappingError naming the file and the entry (``channel 3: no 'column'``).
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from robotio.csv_spec import CsvMapping, FileSpec, Source, TimeSpec
from robotio.errors import MappingError
from signals.schema import (
    CHANNEL_RE,
    GT_PREFIX,
    TIME,
    Channel,
    SchemaError,
    SignalSchema,
    check_label_value,
)

TABLES = ("schema", "file", "channel", "label", "gt", "context")
SCHEMA_KEYS = ("name", "sample_rate_hz", "context_labels", "description")
FILE_KEYS = ("delimiter", "comment", "decimal", "skip_rows", "time")
TIME_KEYS = ("column", "scale", "offset", "rate_hz")
SOURCE_KEYS = ("name", "column", "unit", "group", "description", "scale", "offset")
#: The keys each kind of entry may carry, and those it must carry.
_NO_GROUP = tuple(k for k in SOURCE_KEYS if k != "group")
ALLOWED = {"channel": SOURCE_KEYS, "label": _NO_GROUP, "gt": _NO_GROUP}
REQUIRED = {"channel": ("name", "column", "unit"), "label": ("name", "unit"),
            "gt": ("name", "column")}
# The parsed form lives in robotio/csv_spec.py; re-exported for the importers and tests.
__all__ = ["ALLOWED", "REQUIRED", "CsvMapping", "FileSpec", "Source", "TimeSpec",
           "read_mapping"]


class _Reader:
    """Typed look-ups in the parsed TOML that raise MappingError naming the entry."""

    def __init__(self, path: Path) -> None:
        self.source = str(path)

    def fail(self, key: str | None, message: str) -> MappingError:
        return MappingError(message, source=self.source, key=key)

    def table(self, doc: Mapping[str, Any], name: str, *, required: bool) -> dict[str, Any]:
        value = doc.get(name, None if required else {})
        if value is None:
            raise self.fail(None, f"no [{name}] table")
        if not isinstance(value, dict):
            raise self.fail(name, f"expected a table [{name}], got {_kind(value)}")
        return value

    def keys(self, entry: Mapping[str, Any], key: str, allowed: tuple[str, ...],
             required: tuple[str, ...] = ()) -> None:
        unknown = [k for k in entry if k not in allowed]
        if unknown:
            raise self.fail(key, f"unknown key {unknown[0]!r}; expected {', '.join(allowed)}")
        for k in required:
            if k not in entry:
                raise self.fail(key, f"no {k!r}")

    def text(self, entry: Mapping[str, Any], key: str, name: str, default: str = "") -> str:
        value = entry.get(name, default)
        if not isinstance(value, str):
            raise self.fail(key, f"{name!r} must be a string, got {_kind(value)}")
        return value

    def number(self, entry: Mapping[str, Any], key: str, name: str, default: float, *,
               positive: bool = False) -> float:
        value = entry.get(name, default)
        # TOML booleans are ints to Python; `scale = true` is a mistake, not 1.
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value) or (positive and value <= 0):
            raise self.fail(key, f"{name!r} must be a finite number"
                                 + (" > 0" if positive else "") + f", got {value!r}")
        return float(value)

    def char(self, entry: Mapping[str, Any], name: str, default: str | None) -> str | None:
        if name not in entry:
            return default
        value = self.text(entry, "file", name)
        # A literal '\t' (single-quoted TOML) means the tab, as "\t" does.
        value = {"\\t": "\t", "tab": "\t"}.get(value, value)
        if len(value) != 1 or value in "\r\n":
            raise self.fail("file", f"{name!r} must be one character (\"\\t\" for a tab), "
                                    f"got {value!r}")
        return value


def _kind(value: object) -> str:
    names: dict[type, str] = {dict: "a table", list: "an array", str: "a string"}
    return names.get(type(value), repr(value))


def _schema_table(r: _Reader, doc: Mapping[str, Any]) -> tuple[str, float, tuple[str, ...], str]:
    sch = r.table(doc, "schema", required=True)
    r.keys(sch, "schema", SCHEMA_KEYS, ("name", "sample_rate_hz", "context_labels"))
    name = r.text(sch, "schema", "name")
    if not name.strip():
        raise r.fail("schema", "'name' is empty")
    rate = r.number(sch, "schema", "sample_rate_hz", 0.0, positive=True)
    labels = sch["context_labels"]
    if not isinstance(labels, list) or not all(isinstance(v, str) for v in labels):
        raise r.fail("schema", "'context_labels' must be a list of strings, e.g. "
                               "[\"robot\", \"tool\"]")
    if not labels:
        # Trials live in DIR/<regime>/, named by the labels: a dataset needs at least one.
        raise r.fail("schema", "'context_labels' is empty; name at least one label (e.g. "
                               "[\"robot\"]) that tells recording conditions apart")
    return name, rate, tuple(labels), r.text(sch, "schema", "description")


def _time_spec(r: _Reader, time: object) -> TimeSpec:
    if isinstance(time, str):
        time = {"column": time}
    if not isinstance(time, dict):
        raise r.fail("file.time", "expected { column = \"...\", scale = ... } or "
                                  "{ rate_hz = ... }")
    r.keys(time, "file.time", TIME_KEYS)
    if ("column" in time) == ("rate_hz" in time):
        raise r.fail("file.time", "give exactly one of 'column' (a time column) or 'rate_hz' "
                                  "(logs without stamps, evenly spaced rows)")
    if "rate_hz" in time:
        if "scale" in time or "offset" in time:
            raise r.fail("file.time", "'scale' and 'offset' apply to a time column, not to "
                                      "'rate_hz'")
        return TimeSpec(column=None, rate_hz=r.number(time, "file.time", "rate_hz", 0.0,
                                                      positive=True))
    column = r.text(time, "file.time", "column").strip()
    if not column:
        raise r.fail("file.time", "'column' is empty")
    return TimeSpec(column=column, scale=r.number(time, "file.time", "scale", 1.0),
                    offset=r.number(time, "file.time", "offset", 0.0))


def _file_table(r: _Reader, doc: Mapping[str, Any]) -> FileSpec:
    spec = r.table(doc, "file", required=True)
    r.keys(spec, "file", FILE_KEYS, ("time",))
    skip = spec.get("skip_rows", 0)
    if isinstance(skip, bool) or not isinstance(skip, int) or skip < 0:
        raise r.fail("file", f"'skip_rows' must be a whole number >= 0, got {skip!r}")
    delimiter = r.char(spec, "delimiter", ",") or ","
    decimal = r.char(spec, "decimal", ".") or "."
    comment = r.char(spec, "comment", None)
    chars = [c for c in (delimiter, decimal, comment) if c]
    if len(set(chars)) < len(chars):
        raise r.fail("file", f"'delimiter' {delimiter!r}, 'decimal' {decimal!r} and 'comment' "
                             f"{comment!r} must be different characters")
    return FileSpec(time=_time_spec(r, spec["time"]), delimiter=delimiter, comment=comment,
                    decimal=decimal, skip_rows=skip)


def _entry(r: _Reader, entry: object, kind: str, key: str) -> tuple[Source, Channel]:
    if not isinstance(entry, dict):
        raise r.fail(key, f"expected a table, got {_kind(entry)}")
    r.keys(entry, key, ALLOWED[kind], REQUIRED[kind])
    name = r.text(entry, key, "name").strip()
    if kind == "gt" and name.startswith(GT_PREFIX):
        name = name[len(GT_PREFIX):]
    if not CHANNEL_RE.match(name) or name == TIME or name.startswith(GT_PREFIX):
        raise r.fail(key, f"invalid name {name!r}: use a letter then letters, digits or '_' "
                          f"(at most 64), not {TIME!r} and not starting with {GT_PREFIX!r}")
    column = r.text(entry, key, "column").strip() if "column" in entry else None
    if column == "":
        raise r.fail(key, "'column' is empty")
    out = GT_PREFIX + name if kind == "gt" else name
    source = Source(out, column, key, scale=r.number(entry, key, "scale", 1.0),
                    offset=r.number(entry, key, "offset", 0.0))
    channel = Channel(name, r.text(entry, key, "unit"), r.text(entry, key, "group"),
                      r.text(entry, key, "description"))
    return source, channel


def _entries(r: _Reader, doc: Mapping[str, Any], kind: str) -> list[tuple[Source, Channel]]:
    items = doc.get(kind, [])
    if isinstance(items, dict):
        items = [items]  # a single [gt] table instead of [[gt]]
    if not isinstance(items, list):
        raise r.fail(kind, f"expected [[{kind}]] tables, got {_kind(items)}")
    out = [_entry(r, e, kind, f"{kind} {i}") for i, e in enumerate(items, start=1)]
    seen: dict[str, str] = {}
    for source, _ in out:
        if source.name in seen:
            raise r.fail(source.key, f"name {source.name!r} already used by {seen[source.name]}")
        seen[source.name] = source.key
    return out


def _context(r: _Reader, doc: Mapping[str, Any], labels: tuple[str, ...]) -> dict[str, str]:
    ctx = r.table(doc, "context", required=False)
    out = {}
    for label, value in ctx.items():
        if label not in labels:
            raise r.fail("context", f"undeclared label {label!r}; [schema] context_labels "
                                    f"are {list(labels)}")
        try:
            out[label] = check_label_value(label, value)
        except SchemaError as exc:
            raise r.fail("context", str(exc)) from exc
    return out


def read_mapping(path: Path) -> CsvMapping:
    """Read and check a mapping file, or raise MappingError naming the file and entry."""
    r = _Reader(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MappingError(f"cannot read the mapping file ({exc.strerror or exc})",
                           source=str(path)) from exc
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise MappingError(f"not a TOML file ({exc})", source=str(path)) from exc
    unknown = [k for k in doc if k not in TABLES]
    if unknown:
        raise r.fail(None, f"unknown table [{unknown[0]}]; expected {', '.join(TABLES)}")
    name, rate, labels, description = _schema_table(r, doc)
    file = _file_table(r, doc)
    channels = _entries(r, doc, "channel")
    if not channels:
        raise r.fail(None, "no [[channel]] entries: declare at least one model input")
    gts = _entries(r, doc, "gt")
    label_doc = r.table(doc, "label", required=False)
    # Unlabelled logs still need a label in the schema: declare [label] (name, unit, no
    # column) to match the schema of a model trained on labelled logs.
    label, label_ch = (_entry(r, label_doc, "label", "label") if label_doc
                       else (None, Channel("label", "", description="not recorded")))
    names = {s.name: s.key for s, _ in channels}
    if label is not None and label.name in names:
        raise r.fail("label", f"name {label.name!r} already used by {names[label.name]}")
    try:
        schema = SignalSchema(name=name, channels=tuple(c for _, c in channels), label=label_ch,
                              sample_rate_hz=rate, context_labels=labels,
                              description=description)
    except SchemaError as exc:
        raise r.fail("schema", str(exc)) from exc
    return CsvMapping(path=path, schema=schema, file=file,
                      channels=tuple(s for s, _ in channels), label=label,
                      gt=tuple(s for s, _ in gts), context=_context(r, doc, labels),
                      sha256=hashlib.sha256(raw).hexdigest())
