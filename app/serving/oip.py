"""The Open Inference Protocol's wire rules, shared by the REST routes and the gRPC service.

Both front ends turn their wire format into the same calls here: the context choice
from request ``parameters``, the window from a tensor (JSON values or raw little-endian
bytes), metadata, and the answer's parameters. They serve through the data plane
(``app.serving.dataplane``); only encoding and the error → status mapping differ between
them, so a rule changed here holds for both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from app.schemas.oip import INPUT_NAME, ModelMetadataResponse, TensorMetadata
from app.serving.dataplane import DataPlane, ParamValue, context_parameters
from app.serving.infer import F32, ContextChoice, InferOutcome
from app.serving.inputs import window_policy
from app.serving.numbers import parse_id
from app.serving.signature import CONTEXT_ID, base_context, is_fsr, output_units
from app.serving.signature import context_parameters as schema_parameters
from app.serving.signature import output_names as version_outputs
from registry.errors import InvalidError
from registry.services import ModelVersion

PLATFORM = "onnx_onnxv1"
SERVER_NAME = "tipforce"
EXTENSIONS = ["tipforce_context_parameters", "binary_tensor_data", "model_configuration",
              "model_repository", "statistics"]
#: Request parameters of the protocol itself (binary extension), read by the front end.
PROTOCOL_PARAMETERS = ("binary_data_output",)
STRICT = "strict"  # a named regime without a context is an error (404), not z₀
#: Bytes per element of the datatypes a window may be sent in (converted to FP32).
ITEM_BYTES = {"FP32": 4, "FP64": 8}
_LITTLE_ENDIAN = {"FP32": "<f4", "FP64": "<f8"}


def server_version() -> str:
    """Return the installed tipforce version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tipforce")
    except PackageNotFoundError:
        return "0+unknown"


def database_ready(plane: DataPlane) -> bool:
    """Return whether the database answers and its schema is current."""
    try:
        return plane.registry.schema_is_current()
    except Exception:  # any failure to reach the database means "not ready"
        return False


def model_metadata(plane: DataPlane, name: str, ref: str | None) -> ModelMetadataResponse:
    """Describe the input and outputs of the version ``name`` / ``ref`` names."""
    version = plane.version(name, ref)
    schema = version.signals
    n = len(version.features)
    units = output_units(schema)
    return ModelMetadataResponse(
        name=version.name, versions=[str(version.version)], platform=PLATFORM,
        inputs=[TensorMetadata(name=INPUT_NAME, datatype="FP32", shape=[-1, -1, n])],
        outputs=[TensorMetadata(name=o, datatype="FP32", shape=[-1]) for o in units],
        parameters={"window_t": version.window_t, "sample_rate_hz": version.sample_rate_hz,
                    "features": [f.name for f in version.features],
                    "aliases": list(version.aliases), "d_z": version.d_z,
                    "signal_schema": schema.name,
                    "channels": [{"name": f.name, "unit": f.unit} for f in version.features],
                    "label": {"name": schema.label.name, "unit": schema.label.unit},
                    "output_units": units,
                    "context_labels": list(schema.context_labels),
                    "context_parameters": [*schema_parameters(schema), STRICT],
                    "base_context": base_context(version),
                    "window_policy": window_policy(version), "tags": version.tags})


def choose_context(parameters: Mapping[str, Any] | None) -> ContextChoice:
    """Return the context a request's ``parameters`` choose, or raise InvalidError.

    Every parameter but ``context_id`` (and the protocol's own) names a context label; the
    version's signal schema decides which it reads (``ContextChoice.resolve``), so this
    needs no version and runs before one is looked up.
    """
    params = {k: v for k, v in (parameters or {}).items() if k not in PROTOCOL_PARAMETERS}
    strict = params.pop(STRICT, False)
    if not isinstance(strict, bool):
        raise InvalidError(f"parameter {STRICT!r} must be true or false, got {strict!r}")
    cid = params.pop(CONTEXT_ID, None)
    context_id = parse_id(cid, what=CONTEXT_ID) if cid is not None else None
    for key, value in params.items():
        if not isinstance(value, str):
            raise InvalidError(f"parameter {key!r} must be a string")
    return ContextChoice.of(params, context_id, strict=strict)


def _check_input(name: str, shape: Sequence[int], version: ModelVersion) -> int:
    """Check the input's name and shape; return the number of values the shape holds."""
    n = len(version.features)
    if name != INPUT_NAME:
        raise InvalidError(f"unknown input {name!r}; {version.ref}'s one input is named "
                           f"{INPUT_NAME!r}, shape [B, T, {n}] with T ≥ {version.window_t}",
                           input=name, expected=INPUT_NAME)
    if len(shape) != 3 or any(d < 1 for d in shape):
        raise InvalidError(f"input shape {list(shape)} is not [B, T, {n}] with B, T ≥ 1 "
                           f"({version.ref} takes {n} inputs)")
    return math.prod(shape)  # exact: a huge shape must not overflow int64


def window_from_values(name: str, shape: Sequence[int], data: Any,
                       version: ModelVersion) -> F32:
    """Return the window a tensor of JSON (or protobuf) numbers describes."""
    expected = _check_input(name, shape, version)
    try:
        # Without a dtype first: numpy would turn "1.5" and true into numbers silently.
        # (A true among floats still reads as 1.0: numpy gives float64 and no trace.)
        values = np.asarray(data)
    except ValueError as exc:  # ragged nesting
        raise InvalidError(_NOT_NUMBERS) from exc
    if values.dtype.kind not in "iuf":
        _check_objects(values)
    try:  # numbers, or (checked above) an object array of ints, floats and nulls only
        with np.errstate(over="raise"):
            flat = values.astype(np.float32).reshape(-1)
    except (OverflowError, FloatingPointError) as exc:  # past float64's range, or FP32's
        raise _out_of_range(name) from exc
    if flat.size != expected:
        raise InvalidError(f"input has {flat.size} values but shape {list(shape)} needs "
                           f"{expected}")
    return flat.reshape(tuple(shape))


_NOT_NUMBERS = "input data must be numbers (flat row-major, or nested like the shape)"
_KIND_WORDS = {"b": "true/false", "U": "strings", "S": "strings", "c": "complex numbers"}


def _check_objects(values: np.ndarray) -> None:
    """Refuse data numpy did not read as numbers, naming what it holds instead."""
    if values.dtype.kind in _KIND_WORDS:
        raise InvalidError(f"{_NOT_NUMBERS}; got {_KIND_WORDS[values.dtype.kind]}")
    # An object array: integers past int64 (checked for range below), JSON nulls (NaN: a
    # missing sample, which the window check names), or a mix.
    for v in values.reshape(-1):
        if isinstance(v, bool) or not (v is None or isinstance(v, int | float)):
            raise InvalidError(f"{_NOT_NUMBERS}; got {type(v).__name__} {v!r:.40}")


def window_from_bytes(name: str, shape: Sequence[int], datatype: str,
                      raw: bytes | memoryview, version: ModelVersion) -> F32:
    """Return the window raw row-major little-endian bytes hold (binary tensor data)."""
    expected = _check_input(name, shape, version)
    if datatype not in ITEM_BYTES:
        raise InvalidError(f"input {name!r} has datatype {datatype!r}; send FP32 "
                           "(FP64 is converted)")
    need = expected * ITEM_BYTES[datatype]
    if len(raw) != need:
        raise InvalidError(f"input {name!r} with shape {list(shape)} and datatype {datatype} "
                           f"needs {need} bytes, got {len(raw)}")
    flat = np.frombuffer(raw, dtype=_LITTLE_ENDIAN[datatype])
    # The bytes start wherever the JSON header ended: copy when that is not aligned.
    copy = datatype != "FP32" or not flat.flags.aligned
    try:
        with np.errstate(over="raise"):
            return flat.astype(np.float32, copy=copy).reshape(tuple(shape))
    except FloatingPointError as exc:  # an FP64 value past FP32's range
        raise _out_of_range(name) from exc


def _out_of_range(name: str) -> InvalidError:
    return InvalidError(f"input {name!r} has a value outside FP32's range (±3.4e38)",
                        input=name)


def output_names(version: ModelVersion, requested: Sequence[str] | None) -> list[str]:
    """Return the outputs to answer (default: all), refusing names the version lacks."""
    outputs = version_outputs(version.signals)
    if not requested:
        return list(outputs)
    unknown = [n for n in requested if n not in outputs]
    if unknown:
        raise InvalidError(f"unknown output(s) {unknown}; {version.ref}'s outputs are "
                           f"{', '.join(outputs)}", unknown=unknown, outputs=list(outputs))
    return list(requested)


def outcome_parameters(out: InferOutcome) -> dict[str, ParamValue]:
    """Return the response parameters: which context answered (or z₀ and why), OOD flag."""
    params = context_parameters(out.chosen)
    params.update(out.ood or {})
    return params


def outcome_values(out: InferOutcome) -> dict[str, F32]:
    """Return each output's values by name (force_adc and force_n, or the label's)."""
    if is_fsr(out.version.signals):
        return {"force_adc": out.force_adc, "force_n": out.force_n}
    return {out.version.signals.label.name: out.force_adc}
