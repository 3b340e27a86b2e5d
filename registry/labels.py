"""Context labels at the registry's edge: one mapping from ``labels=`` or ``surface=``/``tool=``.

A context is a mapping of every context label of a version's signal schema to a value
(``signals.SignalSchema.context``); the bank keys it by its canonical string
(``surface=wood,tool=standard``). Services take ``labels=`` and, so that the callers written
for the swab keep working, ``surface=`` and ``tool=``, which become the swab's two labels.
Schema errors become the registry's ``InvalidError`` here, with the label at fault.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import computed_field
from sqlalchemy import ColumnElement
from sqlalchemy.orm import InstrumentedAttribute

from registry.errors import InvalidError
from registry.models.entities import Entity
from signals.schema import (
    LABEL_NAME_RE,
    RESERVED,
    SchemaError,
    SignalSchema,
    check_label_value,
    format_key,
)

#: Width of the ``context_key`` columns.
MAX_KEY_LENGTH = 512


class Labelled(Entity):
    """An entity keyed by context labels; ``surface`` and ``tool`` read the swab's two."""

    labels: dict[str, str]
    context_key: str

    @computed_field  # type: ignore[prop-decorator]
    @property
    def surface(self) -> str | None:
        """Return the ``surface`` label (swab contexts), None for other schemas."""
        return self.labels.get("surface")

    @computed_field  # type: ignore[prop-decorator]
    @property
    def tool(self) -> str | None:
        """Return the ``tool`` label (swab contexts), None for other schemas."""
        return self.labels.get("tool")


def given_labels(*, labels: Mapping[str, Any] | None = None, surface: str | None = None,
                 tool: str | None = None) -> dict[str, Any] | None:
    """Return the context a caller named, as labels or as the swab's surface and tool.

    None when neither was given; giving both forms, or one of surface and tool, is refused.
    """
    if labels is not None:
        if not isinstance(labels, Mapping):
            raise InvalidError(f"context labels must be a mapping of label to value, got "
                               f"{type(labels).__name__}", field="labels")
        if surface is not None or tool is not None:
            raise InvalidError("name the context by its labels or by surface and tool, not "
                               "both", labels=dict(labels), surface=surface, tool=tool)
        return dict(labels)
    if surface is None and tool is None:
        return None
    if surface is None or tool is None:
        missing = "surface" if surface is None else "tool"
        raise InvalidError(f"give both surface and tool (or the context's labels); {missing} "
                           "is missing", field=missing, missing=[missing])
    return {"surface": surface, "tool": tool}


def required_labels(*, labels: Mapping[str, Any] | None = None, surface: str | None = None,
                    tool: str | None = None) -> dict[str, Any]:
    """Return the context a caller named, or raise InvalidError when none was."""
    found = given_labels(labels=labels, surface=surface, tool=tool)
    if found is None:
        raise InvalidError("name the context: labels={label: value, ...}, or surface and tool")
    return found


def schema_invalid(exc: SchemaError) -> InvalidError:
    """Return a signal schema error as the registry's InvalidError, naming the label."""
    return InvalidError.from_schema(exc)


def context_key(context: Mapping[str, str]) -> str:
    """Return a checked context's canonical key, refusing one too long to store."""
    key = format_key(context)
    if len(key) > MAX_KEY_LENGTH:
        raise InvalidError(f"context key {key[:60]!r}… is {len(key)} characters; at most "
                           f"{MAX_KEY_LENGTH} can be stored", context_key=key[:MAX_KEY_LENGTH])
    return key


def check_context(schema: SignalSchema, labels: Mapping[str, Any], *,
                  what: str = "context") -> tuple[dict[str, str], str]:
    """Return ``labels`` checked against a schema (in its label order) and their key."""
    try:
        context = schema.context(labels, what=what)
    except SchemaError as exc:
        raise schema_invalid(exc) from exc
    return context, context_key(context)


def check_label_syntax(labels: Mapping[str, Any], *,
                       what: str = "context") -> tuple[dict[str, str], str]:
    """Return labels whose names and values are well formed (no schema), and their key."""
    if not labels:
        raise InvalidError(f"{what}: give at least one context label", field="labels")
    out: dict[str, str] = {}
    for name, value in labels.items():
        if not isinstance(name, str) or not LABEL_NAME_RE.match(name) or name in RESERVED:
            raise InvalidError(
                f"{what}: invalid context label {name!r}: use 1-32 lowercase letters, digits "
                f"or '_' starting with a letter, and none of {sorted(RESERVED)}",
                field=str(name))
        try:
            out[name] = check_label_value(name, value)
        except SchemaError as exc:
            raise schema_invalid(exc) from exc
    return out, context_key(out)


def label_filter(*, labels: Mapping[str, Any] | None = None, surface: str | None = None,
                 tool: str | None = None) -> dict[str, str]:
    """Return the labels a list is filtered by (each given pair must match; may be partial)."""
    if labels is not None and (surface is not None or tool is not None):
        raise InvalidError("filter by labels or by surface and tool, not both",
                           labels=dict(labels), surface=surface, tool=tool)
    wanted = dict(labels) if labels is not None else {
        k: v for k, v in (("surface", surface), ("tool", tool)) if v is not None}
    for name, value in wanted.items():
        if not isinstance(value, str):
            raise InvalidError(f"filter label {name!r} must be a string, got {value!r}",
                               field=str(name))
    return wanted


def label_clauses(column: InstrumentedAttribute[Any],
                  wanted: Mapping[str, str]) -> list[ColumnElement[bool]]:
    """Return SQL conditions that a JSON labels column holds every wanted pair."""
    return [column[name].as_string() == value for name, value in wanted.items()]
