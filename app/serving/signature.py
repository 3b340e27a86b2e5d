"""What a version's requests and answers look like, read from its signal schema.

A swab version (its label is the FSR in ADC counts) answers ``force_adc`` and ``force_n``
(newton by the version's calibration) and names a context by ``surface`` and ``tool``; a
version of any other schema answers one output named after its label, in the label's
unit, and names a context by its own context labels (``instrument``, ``jaw``,
``condition``). REST, gRPC, the stream and the adaptation upload read these facts here.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from registry.errors import InvalidError
from registry.services import ModelVersion
from signals.schema import SchemaError, SignalSchema
from signals.swab import BASELINE, SWAB

SWAB_OUTPUTS = ("force_adc", "force_n")
CONTEXT_ID = "context_id"


def is_fsr(schema: SignalSchema) -> bool:
    """Return whether the schema's label is the swab's FSR (ADC counts → newton)."""
    return (schema.label.name, schema.label.unit) == (SWAB.label.name, SWAB.label.unit)


def output_units(schema: SignalSchema) -> dict[str, str]:
    """Return each output the version answers, with its unit, in answer order."""
    if is_fsr(schema):
        return {"force_adc": schema.label.unit, "force_n": "N"}
    return {schema.label.name: schema.label.unit}


def output_names(schema: SignalSchema) -> tuple[str, ...]:
    """Return the outputs the version answers, in answer order."""
    return tuple(output_units(schema))


def estimate_unit(schema: SignalSchema) -> str:
    """Return the unit of the served estimate: newton for the FSR, else the label's unit."""
    return "N" if is_fsr(schema) else schema.label.unit


def context_parameters(schema: SignalSchema) -> tuple[str, ...]:
    """Return the request parameters that choose a context of this schema."""
    return (*schema.context_labels, CONTEXT_ID)


def base_context(version: ModelVersion) -> dict[str, str]:
    """Return the regime z₀ stands for, in label order (swab: wood × standard)."""
    schema = version.signals
    if version.base_context:
        return {k: version.base_context[k] for k in schema.context_labels
                if k in version.base_context}
    if schema.context_labels == SWAB.context_labels:
        return dict(zip(SWAB.context_labels, BASELINE, strict=True))
    return {}


def schema_invalid(exc: SchemaError) -> InvalidError:
    """Return a signal schema error as an InvalidError naming the label or channel."""
    return InvalidError.from_schema(exc)


def checked_context(schema: SignalSchema, labels: Mapping[str, Any], *,
                    what: str = "context") -> dict[str, str]:
    """Return labels checked against the schema, in its label order, or raise InvalidError."""
    try:
        return schema.context(labels, what=what)
    except SchemaError as exc:
        raise schema_invalid(exc) from exc


def parse_context_text(text: str, *, what: str = "context") -> dict[str, str]:
    """Return the labels of ``label=value,label=value`` or of a JSON object."""
    text = text.strip()
    if text.startswith("{"):
        try:
            doc = json.loads(text)
        except ValueError as exc:
            raise InvalidError(f"{what} is not valid JSON: {exc}", field=what) from exc
        if not isinstance(doc, dict) or not all(isinstance(v, str) for v in doc.values()):
            raise InvalidError(f"{what} must map each context label to a string value, got "
                               f"{text[:80]!r}", field=what)
        return {str(k): v for k, v in doc.items()}
    labels: dict[str, str] = {}
    for part in text.split(","):
        name, sep, value = (p.strip() for p in part.partition("="))
        if not sep or not name:
            raise InvalidError(f"{what}: {part.strip()!r} is not label=value; write "
                               "label=value,label=value or a JSON object", field=what)
        if name in labels:
            raise InvalidError(f"{what} names label {name!r} twice", field=name)
        labels[name] = value
    return labels
