"""OIP gRPC messages: request parameters and windows in, answers and Triton's documents out.

The messages are the generated stubs that ``tritonclient[grpc]`` ships; the rules are the
REST routes' (``app.serving.oip``), so this module only moves values between the two.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tritonclient.grpc import service_pb2 as pb

from app.schemas.oip import INPUT_NAME
from app.serving import oip as core
from app.serving.infer import F32, InferOutcome
from registry.errors import InvalidError
from registry.services import ModelVersion


def parameters_of(params: Mapping[str, pb.InferParameter]) -> dict[str, Any]:
    """Return a request's ``parameters`` map as plain values (as the JSON route sees them)."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        which = value.WhichOneof("parameter_choice")
        if which is not None:
            out[key] = getattr(value, which)
    return out


def _parameter(value: str | int | bool | float) -> pb.InferParameter:
    if isinstance(value, bool):
        return pb.InferParameter(bool_param=value)
    if isinstance(value, int):
        return pb.InferParameter(int64_param=value)
    if isinstance(value, float):
        return pb.InferParameter(double_param=value)
    return pb.InferParameter(string_param=value)


def window_of(request: pb.ModelInferRequest, version: ModelVersion) -> F32:
    """Return the window from ``raw_input_contents`` or the typed ``contents``."""
    if len(request.inputs) != 1:
        raise InvalidError(f"the model takes one input ({INPUT_NAME!r} [B, T, "
                           f"{len(version.features)}]), got {len(request.inputs)}")
    tensor = request.inputs[0]
    shape = list(tensor.shape)
    if request.raw_input_contents:
        if len(request.raw_input_contents) != 1:
            raise InvalidError(f"raw_input_contents has {len(request.raw_input_contents)} "
                               "entries for 1 input")
        if tensor.contents.ListFields():  # as REST refuses both data and binary_data_size
            raise InvalidError(f"input {tensor.name!r} has both typed contents and "
                               "raw_input_contents; send one of them")
        return core.window_from_bytes(tensor.name, shape, tensor.datatype,
                                      request.raw_input_contents[0], version)
    if tensor.datatype not in core.ITEM_BYTES:
        raise InvalidError(f"input {tensor.name!r} has datatype {tensor.datatype!r}; send "
                           "FP32 (FP64 is converted)")
    contents = (tensor.contents.fp32_contents if tensor.datatype == "FP32"
                else tensor.contents.fp64_contents)
    return core.window_from_values(tensor.name, shape, contents, version)


def infer_response(request: pb.ModelInferRequest, out: InferOutcome,
                   names: list[str]) -> pb.ModelInferResponse:
    """Encode an outcome with raw little-endian outputs (as Triton answers)."""
    values = core.outcome_values(out)
    response = pb.ModelInferResponse(model_name=out.version.name,
                                     model_version=str(out.version.version), id=request.id)
    for key, value in core.outcome_parameters(out).items():
        response.parameters[key].CopyFrom(_parameter(value))
    for n in names:
        response.outputs.add(name=n, datatype="FP32", shape=[len(values[n])])
        response.raw_output_contents.append(values[n].astype("<f4").tobytes())
    return response


def statistics_message(docs: list[dict[str, Any]]) -> pb.ModelStatisticsResponse:
    """Return Triton's model statistics (the REST JSON form) as the gRPC message."""
    from google.protobuf import json_format

    return json_format.ParseDict({"model_stats": docs}, pb.ModelStatisticsResponse())


def index_message(entries: list[dict[str, str]]) -> pb.RepositoryIndexResponse:
    """Return the repository index (the REST JSON form) as the gRPC message."""
    index = pb.RepositoryIndexResponse.ModelIndex
    return pb.RepositoryIndexResponse(models=[index(**e) for e in entries])
