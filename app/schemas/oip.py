"""Bodies of the Open Inference Protocol (KServe V2 REST), with this server's parameters.

With the binary tensor extension an input carries ``parameters.binary_data_size``
instead of ``data`` (its bytes follow the JSON header), and a binary output carries
``parameters.binary_data_size`` instead of ``data``.

Request ``parameters`` pick the context by the version's context labels (``surface`` +
``tool`` for the swab; e.g. ``instrument``, ``jaw``, ``condition`` for another schema), or
by ``context_id``; without them the baseline context (z₀) is used. The input is
``window`` [B, T, F] FP32 in raw units, F the version's channel count (24 for the swab);
the outputs are the estimate at the last sample of each window, [B] FP32: ``force_adc``
and ``force_n`` for the swab, one output named after the label (in its unit) otherwise.
The model metadata lists them.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from registry.errors import InvalidError

INPUT_NAME = "window"
OUTPUTS = ("force_adc", "force_n")  # a swab version's (app.serving.signature)
Datatype = Literal["FP32", "FP64"]
ParamValue = str | int | float | bool


class Schema(BaseModel):
    """Base of the OIP bodies."""

    model_config = ConfigDict(extra="forbid")


class ServerMetadata(Schema):
    """``GET /v2``."""

    name: str
    version: str
    extensions: list[str]


class TensorMetadata(Schema):
    """One input or output of a model (variable dimensions are -1)."""

    name: str
    datatype: str
    shape: list[int]


class ModelMetadataResponse(Schema):
    """``GET /v2/models/{name}[/versions/{v}]``."""

    name: str
    versions: list[str]
    platform: str
    inputs: list[TensorMetadata]
    outputs: list[TensorMetadata]
    parameters: dict[str, Any] = Field(default_factory=dict)


class ReadyResponse(Schema):
    """``.../ready``: whether the model (or server) can serve now."""

    name: str | None = None
    ready: bool


class RequestInput(Schema):
    """One input tensor: row-major ``data`` (flat or nested), or binary tensor data."""

    name: str = Field(examples=[INPUT_NAME])
    shape: list[int] = Field(examples=[[1, 2, 24]])
    datatype: Datatype = Field(default="FP32", description="FP32 (FP64 is converted)")
    parameters: dict[str, ParamValue] | None = Field(
        default=None, description="`binary_data_size`: the tensor's bytes follow the JSON "
        "header (binary tensor extension) instead of `data`")
    data: list[Any] | None = None

    def binary_size(self) -> int | None:
        """Return ``parameters.binary_data_size``, or None for a tensor sent as JSON."""
        size = (self.parameters or {}).get("binary_data_size")
        if size is None:
            return None
        if isinstance(size, bool) or not isinstance(size, int) or size < 0:
            raise InvalidError(f"input {self.name!r}: binary_data_size must be a byte count "
                               f"≥ 0, got {size!r}")
        return size


class RequestOutput(Schema):
    """An output the client wants (default: all); ``parameters.binary_data`` asks for bytes."""

    name: str = Field(max_length=64, examples=["force_n"],
                      description="one of the version's outputs (its metadata lists them)")
    parameters: dict[str, ParamValue] | None = None


_EXAMPLE_REQUEST: dict[str, Any] = {
    "id": "req-1",
    "parameters": {"surface": "steel", "tool": "hard"},
    "inputs": [{"name": "window", "shape": [1, 2, 24], "datatype": "FP32",
                "data": [0.0] * 48}],
}


class InferenceRequest(Schema):
    """``POST .../infer``."""

    model_config = ConfigDict(extra="forbid",
                              json_schema_extra={"examples": [_EXAMPLE_REQUEST]})

    id: str | None = Field(default=None, max_length=256)
    parameters: dict[str, ParamValue] | None = Field(
        default=None, description="the version's context labels (`surface` + `tool` for "
        "the swab), or `context_id` (none: the baseline context); `binary_data_output: true` "
        "answers every output as binary tensor data")
    inputs: list[RequestInput] = Field(min_length=1, max_length=1)
    outputs: list[RequestOutput] | None = None


class ResponseOutput(Schema):
    """One output tensor: ``data``, or ``parameters.binary_data_size`` bytes after the header."""

    name: str
    shape: list[int]
    datatype: str
    parameters: dict[str, ParamValue] | None = None
    data: list[float] | None = None


class InferenceResponse(Schema):
    """The answer to ``POST .../infer``; ``parameters`` say which context was used."""

    model_name: str
    model_version: str
    id: str | None = None
    parameters: dict[str, ParamValue] = Field(default_factory=dict)
    outputs: list[ResponseOutput]


class OipError(Schema):
    """Every OIP error: ``{"error": "..."}``."""

    error: str
