"""Bodies of the Open Inference Protocol (KServe V2 REST), with this server's parameters.

Request ``parameters`` pick the context: ``surface`` + ``tool``, or ``context_id``;
without them the baseline context (z₀) is used. The input is ``window`` [B, T, 24] FP32
in raw units; the outputs are ``force_adc`` and ``force_n`` [B] FP32, the force at the
last sample of each window.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

INPUT_NAME = "window"
INPUT_ALIASES = ("window", "x")
OUTPUTS = ("force_adc", "force_n")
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
    """One input tensor, row-major data (flat or nested)."""

    name: str = Field(examples=[INPUT_NAME])
    shape: list[int] = Field(examples=[[1, 2, 24]])
    datatype: Datatype = "FP32"
    parameters: dict[str, ParamValue] | None = None
    data: list[Any]


class RequestOutput(Schema):
    """An output the client wants (default: both)."""

    name: Literal["force_adc", "force_n"]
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
    parameters: dict[str, ParamValue] | None = None
    inputs: list[RequestInput] = Field(min_length=1, max_length=1)
    outputs: list[RequestOutput] | None = None


class ResponseOutput(Schema):
    """One output tensor."""

    name: str
    shape: list[int]
    datatype: str
    parameters: dict[str, ParamValue] | None = None
    data: list[float]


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
