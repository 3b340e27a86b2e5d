"""A signal schema: which channels a trial, a dataset and a model version carry, and why.

A schema declares the model inputs (name, unit, group), the label (name, unit), the sample
rate and the context labels that name a regime (``surface``, ``tool`` for the swab;
``instrument``, ``jaw``, ``condition`` for the da Vinci instrument rig). Every layer reads
the schema instead of assuming the UR5e's 24 columns: the trial format checks columns
against it, training selects its channels, export writes it into ``artifacts.json``, the
registry stores it with the version, and the server checks uploads and requests with it.

A context is a mapping of every context label to a value; ``context_key`` writes it as one
canonical string (``surface=wood,tool=standard``) that the context bank keys on.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from signals.errors import TipforceError

SCHEMA_FORMAT = "tipforce.signals/1"
CHANNEL_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")
LABEL_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
LABEL_VALUE_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}$")
#: Names a context label may not take: the time column, request parameters of the server.
RESERVED = frozenset({"t", "context_id", "context", "binary_data_output", "strict", "id"})
TIME = "t"
GT_PREFIX = "gt_"


class SchemaError(TipforceError, ValueError):
    """Data does not match a signal schema; the message names the channel or label.

    ``field`` is the channel or context label at fault; ``missing`` and ``extra`` list
    what was expected but absent, and what was present but not declared.
    """

    def __init__(self, message: str, *, field: str | None = None,
                 missing: Iterable[str] = (), extra: Iterable[str] = ()) -> None:
        super().__init__(message)
        self.field = field
        self.missing = list(missing)
        self.extra = list(extra)


@dataclass(frozen=True)
class Channel:
    """One column of a trial: its name, its unit, and the group an ablation removes it by."""

    name: str
    unit: str
    group: str = ""
    description: str = ""

    def to_dict(self) -> dict[str, str]:
        """Return the channel as plain JSON values (empty fields left out)."""
        out = {"name": self.name, "unit": self.unit}
        if self.group:
            out["group"] = self.group
        if self.description:
            out["description"] = self.description
        return out

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Channel:
        """Build a channel from ``to_dict`` output, or raise SchemaError saying what is off."""
        if not isinstance(doc, Mapping) or "name" not in doc or "unit" not in doc:
            raise SchemaError(f"a channel needs a name and a unit, got {doc!r}")
        return cls(name=str(doc["name"]), unit=str(doc["unit"]), group=str(doc.get("group", "")),
                   description=str(doc.get("description", "")))


@dataclass(frozen=True)
class SignalSchema:
    """The channels, label, rate and context labels of one kind of recording."""

    name: str
    channels: tuple[Channel, ...]
    label: Channel
    sample_rate_hz: float
    context_labels: tuple[str, ...]
    description: str = ""
    #: Free-form facts that travel with the schema (e.g. the label's newton conversion).
    extra: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        names = [c.name for c in self.channels]
        if not names:
            raise SchemaError(f"schema {self.name!r} declares no input channels")
        for n in [*names, self.label.name]:
            if not CHANNEL_RE.match(n) or n == TIME or n.startswith(GT_PREFIX):
                raise SchemaError(
                    f"invalid channel name {n!r}: use a letter then letters, digits or '_' "
                    f"(at most 64), not {TIME!r} and not starting with {GT_PREFIX!r}", field=n)
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup or self.label.name in names:
            raise SchemaError(f"schema {self.name!r}: channel(s) "
                              f"{dup or [self.label.name]} declared twice", field=(dup or
                                                                                  [self.label.name])[0])
        if not self.sample_rate_hz > 0:
            raise SchemaError(f"sample rate must be > 0 Hz, got {self.sample_rate_hz}",
                              field="sample_rate_hz")
        for lab in self.context_labels:
            if not LABEL_NAME_RE.match(lab) or lab in RESERVED:
                raise SchemaError(
                    f"invalid context label {lab!r}: use 1-32 lowercase letters, digits or "
                    f"'_' starting with a letter, and none of {sorted(RESERVED)}", field=lab)
        twice = sorted({k for k in self.context_labels if self.context_labels.count(k) > 1})
        if twice:
            raise SchemaError(f"schema {self.name!r}: context label(s) {twice} declared twice",
                              field=twice[0])

    # -- channels ----------------------------------------------------------------------
    @property
    def feature_names(self) -> tuple[str, ...]:
        """Return the input channel names in model order."""
        return tuple(c.name for c in self.channels)

    @property
    def columns(self) -> tuple[str, ...]:
        """Return the fixed leading columns of a trial file: t, the inputs, the label."""
        return (TIME, *self.feature_names, self.label.name)

    @property
    def units(self) -> dict[str, str]:
        """Return each fixed column's unit."""
        return {TIME: "s", **{c.name: c.unit for c in self.channels},
                self.label.name: self.label.unit}

    def groups(self) -> dict[str, tuple[str, ...]]:
        """Return the channel groups (for input ablations), in declaration order."""
        out: dict[str, list[str]] = {}
        for c in self.channels:
            if c.group:
                out.setdefault(c.group, []).append(c.name)
        return {g: tuple(v) for g, v in out.items()}

    def channel(self, name: str) -> Channel:
        """Return the input channel or label called ``name``, or raise SchemaError."""
        for c in (*self.channels, self.label):
            if c.name == name:
                return c
        raise SchemaError(f"schema {self.name!r} has no channel {name!r}; its channels: "
                          f"{', '.join(self.feature_names)} (label {self.label.name})",
                          field=name)

    def check_channels(self, names: Iterable[str], *, what: str = "the data") -> None:
        """Raise SchemaError unless ``names`` are exactly this schema's inputs, in order."""
        got = list(names)
        want = list(self.feature_names)
        if got == want:
            return
        missing = [c for c in want if c not in got]
        extra = [c for c in got if c not in want]
        if missing or extra:
            parts = []
            if missing:
                parts.append(f"missing channel(s) {missing}")
            if extra:
                parts.append(f"extra channel(s) {extra}")
            raise SchemaError(f"{what}: {'; '.join(parts)}; schema {self.name!r} expects "
                              f"{want}", field=(missing or extra)[0], missing=missing,
                              extra=extra)
        first = next(i for i, (a, b) in enumerate(zip(got, want, strict=True)) if a != b)
        raise SchemaError(f"{what}: channel {first + 1} is {got[first]!r}, expected "
                          f"{want[first]!r} (schema {self.name!r} order: {want})",
                          field=got[first])

    # -- contexts ----------------------------------------------------------------------
    def context(self, labels: Mapping[str, Any], *, what: str = "context") -> dict[str, str]:
        """Return ``labels`` as a checked context in this schema's label order.

        Raises SchemaError naming a missing or undeclared label, or a malformed value.
        """
        missing = [k for k in self.context_labels if k not in labels]
        extra = [k for k in labels if k not in self.context_labels]
        if missing or extra:
            parts = []
            if missing:
                parts.append(f"missing label(s) {missing}")
            if extra:
                parts.append(f"undeclared label(s) {extra}")
            raise SchemaError(f"{what}: {'; '.join(parts)}; schema {self.name!r} names a "
                              f"regime by {list(self.context_labels)}",
                              field=(missing or extra)[0], missing=missing, extra=extra)
        out: dict[str, str] = {}
        for k in self.context_labels:
            out[k] = check_label_value(k, labels[k])
        return out

    def context_key(self, labels: Mapping[str, Any]) -> str:
        """Return the canonical key of a context, e.g. ``surface=wood,tool=standard``."""
        return format_key(self.context(labels))

    def regime_name(self, labels: Mapping[str, Any]) -> str:
        """Return a dataset folder name for a context (values joined by ``__``)."""
        return "__".join(self.context(labels).values())

    # -- (de)serialisation -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Return the schema as plain JSON values."""
        doc: dict[str, Any] = {
            "format": SCHEMA_FORMAT, "name": self.name,
            "channels": [c.to_dict() for c in self.channels], "label": self.label.to_dict(),
            "sample_rate_hz": float(self.sample_rate_hz),
            "context_labels": list(self.context_labels),
        }
        if self.description:
            doc["description"] = self.description
        if self.extra:
            doc["extra"] = dict(self.extra)
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> SignalSchema:
        """Build a schema from ``to_dict`` output, or raise SchemaError naming the problem."""
        if not isinstance(doc, Mapping):
            raise SchemaError(f"a signal schema is a JSON object, got {type(doc).__name__}")
        fmt = doc.get("format", SCHEMA_FORMAT)
        if fmt != SCHEMA_FORMAT:
            raise SchemaError(f"signal schema format {fmt!r}, expected {SCHEMA_FORMAT!r}")
        missing = [k for k in ("name", "channels", "label", "sample_rate_hz", "context_labels")
                   if k not in doc]
        if missing:
            raise SchemaError(f"signal schema lacks {missing}", field=missing[0], missing=missing)
        try:
            rate = float(doc["sample_rate_hz"])
        except (TypeError, ValueError) as exc:
            raise SchemaError(f"sample_rate_hz must be a number, got {doc['sample_rate_hz']!r}",
                              field="sample_rate_hz") from exc
        return cls(name=str(doc["name"]),
                   channels=tuple(Channel.from_dict(c) for c in doc["channels"]),
                   label=Channel.from_dict(doc["label"]), sample_rate_hz=rate,
                   context_labels=tuple(str(v) for v in doc["context_labels"]),
                   description=str(doc.get("description", "")),
                   extra=dict(doc.get("extra") or {}))

    def digest(self) -> str:
        """Return a sha256 of what makes data compatible: channels, label, rate, labels."""
        core = {k: v for k, v in self.to_dict().items() if k not in ("description", "extra")}
        return hashlib.sha256(json.dumps(core, sort_keys=True).encode()).hexdigest()

    def differences(self, other: SignalSchema) -> list[str]:
        """Return what differs between two schemas (empty: data of one fits the other)."""
        out = []
        if self.feature_names != other.feature_names:
            missing = [c for c in self.feature_names if c not in other.feature_names]
            extra = [c for c in other.feature_names if c not in self.feature_names]
            out.append(f"channels: missing {missing}, extra {extra}" if missing or extra
                       else f"channel order {list(other.feature_names)} instead of "
                            f"{list(self.feature_names)}")
        theirs = {c.name: c.unit for c in other.channels}
        for a in self.channels:
            if a.name in theirs and theirs[a.name] != a.unit:
                out.append(f"channel {a.name!r} in {theirs[a.name]!r}, expected {a.unit!r}")
        if (self.label.name, self.label.unit) != (other.label.name, other.label.unit):
            out.append(f"label {other.label.name!r} [{other.label.unit}], expected "
                       f"{self.label.name!r} [{self.label.unit}]")
        if abs(self.sample_rate_hz - other.sample_rate_hz) > 1e-9 * self.sample_rate_hz:
            out.append(f"sample rate {other.sample_rate_hz:g} Hz, expected "
                       f"{self.sample_rate_hz:g} Hz")
        if self.context_labels != other.context_labels:
            out.append(f"context labels {list(other.context_labels)}, expected "
                       f"{list(self.context_labels)}")
        return out


def check_label_value(label: str, value: Any) -> str:
    """Return a context label's value as text, or raise SchemaError saying what is allowed."""
    if isinstance(value, bool) or not isinstance(value, str | int):
        raise SchemaError(f"context label {label!r} must be a string, got {value!r}",
                          field=label)
    text = str(value)
    if not LABEL_VALUE_RE.match(text):
        raise SchemaError(
            f"invalid value {text!r} for context label {label!r}: use 1-64 letters, digits, "
            "'_', '.', '+' or '-', starting with a letter or digit", field=label)
    return text


def format_key(context: Mapping[str, str]) -> str:
    """Write a checked context as its canonical key (labels in the given order)."""
    return ",".join(f"{k}={v}" for k, v in context.items())


def parse_key(key: str) -> dict[str, str]:
    """Read a canonical key (``a=1,b=2``) back into a context mapping."""
    out: dict[str, str] = {}
    for part in key.split(",") if key else []:
        name, sep, value = part.partition("=")
        if not sep:
            raise SchemaError(f"context key part {part!r} is not label=value")
        out[name] = value
    return out
