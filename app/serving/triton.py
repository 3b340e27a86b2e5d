"""Triton's model configuration and repository index, as REST JSON and as gRPC messages.

The configuration is what Triton's ``config.pbtxt`` says of a model (name, platform,
inputs and outputs with their dims, the version policy) plus this server's facts as
string parameters (window policy, signal schema, context labels, base context). It is
built once as a dict in Triton's REST form; the gRPC message is parsed from the same dict.
"""

from __future__ import annotations

import json
from typing import Any

from app.serving.inputs import window_policy
from app.serving.signature import base_context, context_parameters, output_units
from registry.services import SPEC_ROLE, ModelVersion, Registry

PLATFORM = "onnxruntime_onnx"  # Triton's name for ONNX models (OIP metadata: onnx_onnxv1)
BACKEND = "onnxruntime"
INPUT_NAME = "window"


def model_config(version: ModelVersion) -> dict[str, Any]:
    """Return a version's model configuration in the JSON form of Triton's REST API."""
    schema = version.signals
    facts: dict[str, Any] = {
        "window_t": version.window_t, "window_policy": window_policy(version),
        "sample_rate_hz": version.sample_rate_hz, "signal_schema": schema.name,
        "label": {"name": schema.label.name, "unit": schema.label.unit},
        "output_units": output_units(schema), "context_labels": list(schema.context_labels),
        "context_parameters": list(context_parameters(schema)),
        "base_context": base_context(version), "d_z": version.d_z,
        "aliases": list(version.aliases), "tags": version.tags}
    return {
        "name": version.name, "platform": PLATFORM, "backend": BACKEND,
        # 0: the batch dimension is explicit in the dims (B, T, F), as the graphs take it.
        "max_batch_size": 0,
        "version_policy": {"specific": {"versions": [version.version]}},
        "input": [{"name": INPUT_NAME, "data_type": "TYPE_FP32",
                   "dims": [-1, -1, len(version.features)]}],
        "output": [{"name": n, "data_type": "TYPE_FP32", "dims": [-1]}
                   for n in output_units(schema)],
        "parameters": {k: {"string_value": v if isinstance(v, str) else json.dumps(v)}
                       for k, v in facts.items()},
    }


def repository_index(registry: Registry, *, ready_only: bool = False) -> list[dict[str, str]]:
    """Return every version of every model with its state, as Triton's repository index.

    ``READY``: a version the server serves (it loads on first use); ``UNAVAILABLE`` with
    the reason otherwise (archived, or a bare graph registered without its artifact set).
    """
    out = []
    for model in registry.list_models():
        for v in registry.list_versions(model.name):
            servable = SPEC_ROLE in {a.role for a in v.artifacts}
            reason = ("" if v.status == "ready" and servable else
                      "archived" if v.status != "ready" else
                      "registered as a bare graph (no artifact set): not servable")
            if ready_only and reason:
                continue
            out.append({"name": model.name, "version": str(v.version),
                        "state": "UNAVAILABLE" if reason else "READY", "reason": reason})
    return out


def config_message(doc: dict[str, Any]) -> Any:
    """Return the configuration dict as a ``inference.ModelConfig`` protobuf message."""
    from google.protobuf import json_format
    from tritonclient.grpc import model_config_pb2

    return json_format.ParseDict(doc, model_config_pb2.ModelConfig())
