"""Triton parity with Triton's own clients (http and grpc, default options): model config,
repository index and model statistics; a clean, counted UNIMPLEMENTED for the rest; HTTP
and gRPC agree on readiness; every failed inference request is counted once (issue 31).
"""

from __future__ import annotations

import logging
import re

import grpc as grpc_lib
import httpx
import numpy as np
import pytest
import tritonclient.grpc as grpcclient
import tritonclient.http as httpclient
from tritonclient.grpc import service_pb2 as pb
from tritonclient.grpc import service_pb2_grpc as pb_grpc
from tritonclient.utils import InferenceServerException

from tests.app.served import (
    Served,
    body,
    grpc,
    rest,
    served_app,  # noqa: F401  (the fixture `served`)
    windows,
)


def _http(s: Served) -> httpclient.InferenceServerClient:
    return httpclient.InferenceServerClient(s.url.removeprefix("http://"))


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_model_config_over_http_and_grpc(served: Served, model: str) -> None:
    width, outputs = (24, ["force_adc", "force_n"]) if model == "tiny" else (3, ["grip_torque"])
    with _http(served) as c:
        cfg = c.get_model_config(model)
        assert cfg == c.get_model_config(model, "1") == c.get_model_config(model, "production")
    assert cfg["name"] == model
    assert cfg["platform"] == "onnxruntime_onnx"
    assert cfg["input"] == [{"name": "window", "data_type": "TYPE_FP32", "dims": [-1, -1, width]}]
    assert [o["name"] for o in cfg["output"]] == outputs
    policy = cfg["parameters"]["window_policy"]["string_value"]
    assert '"rule": "T >= window_t"' in policy
    with grpcclient.InferenceServerClient(served.grpc) as g:
        gc = g.get_model_config(model, as_json=True)["config"]
    assert gc["name"] == model
    assert gc["input"][0]["dims"] == ["-1", "-1", str(width)]  # int64 as JSON strings
    assert [o["name"] for o in gc["output"]] == outputs
    assert gc["parameters"] == cfg["parameters"]
    with _http(served) as c, pytest.raises(InferenceServerException) as err:
        c.get_model_config("nope")
    assert err.value.status() == "404"
    with grpcclient.InferenceServerClient(served.grpc) as g, \
            pytest.raises(InferenceServerException) as gerr:
        g.get_model_config("nope")
    assert gerr.value.status() == "StatusCode.NOT_FOUND"


def test_repository_index_over_http_and_grpc(served: Served) -> None:
    with _http(served) as c:
        index = c.get_model_repository_index()
    assert sorted((m["name"], m["version"], m["state"]) for m in index) == [
        ("rig", "1", "READY"), ("tiny", "1", "READY")]
    with grpcclient.InferenceServerClient(served.grpc) as g:
        gindex = g.get_model_repository_index(as_json=True)["models"]
    assert sorted((m["name"], m["version"], m["state"]) for m in gindex) == [
        ("rig", "1", "READY"), ("tiny", "1", "READY")]
    # An archived version shows UNAVAILABLE, and "ready" leaves it out.
    served.app.state.services.registry.set_version_status(name="rig", version=1,
                                                          status="archived")
    with _http(served) as c:
        states = {m["name"]: (m["state"], m["reason"]) for m in c.get_model_repository_index()}
    assert states["rig"] == ("UNAVAILABLE", "archived")
    r = served.client.post("/v2/repository/index", json={"ready": True})
    assert [m["name"] for m in r.json()] == ["tiny"]


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_model_statistics_count_requests_windows_and_durations(served: Served,
                                                               model: str) -> None:
    x = windows(model, 4)
    for _ in range(2):
        assert rest(served, model, x).status_code == 200
    grpc(served, model, x[:3])
    assert rest(served, model, x[:, :2]).status_code == 400  # too short: a failure
    with _http(served) as c:
        (st,) = c.get_inference_statistics(model)["model_stats"]
        assert c.get_inference_statistics(model, "1")["model_stats"] == [st]
        every = c.get_inference_statistics()["model_stats"]
    assert st["name"] == model
    assert st["version"] == "1"
    assert st["inference_count"] == 4 + 4 + 3  # windows
    assert st["execution_count"] == 3  # model calls
    inf = st["inference_stats"]
    assert inf["success"]["count"] == 3
    assert inf["success"]["ns"] > 0
    assert inf["fail"]["count"] == 1
    assert inf["compute_infer"]["count"] == 3
    assert inf["compute_infer"]["ns"] > 0
    assert inf["compute_infer"]["ns"] <= inf["success"]["ns"]
    assert sorted(b["batch_size"] for b in st["batch_stats"]) == [3, 4]
    assert st["last_inference"] > 0
    assert [s["name"] for s in every] == [model]
    with grpcclient.InferenceServerClient(served.grpc) as g:
        gst = g.get_inference_statistics(model, as_json=True)["model_stats"][0]
    assert int(gst["inference_count"]) == 11
    assert int(gst["inference_stats"]["fail"]["count"]) == 1
    # A version not called yet has zero counts; an unknown model is a 404 / NOT_FOUND.
    other = "rig" if model == "tiny" else "tiny"
    with _http(served) as c:
        assert c.get_inference_statistics(other, "1")["model_stats"][0][
            "inference_count"] == 0
        with pytest.raises(InferenceServerException) as err:
            c.get_inference_statistics("nope")
    assert err.value.status() == "404"


def test_other_grpc_methods_answer_unimplemented_cleanly_and_are_counted(
        served: Served, caplog: pytest.LogCaptureFixture) -> None:
    calls = [("RepositoryModelLoad", pb.RepositoryModelLoadRequest(model_name="tiny")),
             ("RepositoryModelUnload", pb.RepositoryModelUnloadRequest(model_name="tiny")),
             ("SystemSharedMemoryStatus", pb.SystemSharedMemoryStatusRequest()),
             ("TraceSetting", pb.TraceSettingRequest()),
             ("LogSettings", pb.LogSettingsRequest()),
             ("CudaSharedMemoryStatus", pb.CudaSharedMemoryStatusRequest())]
    with caplog.at_level(logging.ERROR), grpc_lib.insecure_channel(served.grpc) as channel:
        stub = pb_grpc.GRPCInferenceServiceStub(channel)
        for method, request in calls:
            with pytest.raises(grpc_lib.RpcError) as err:
                getattr(stub, method)(request, timeout=10)
            assert err.value.code() == grpc_lib.StatusCode.UNIMPLEMENTED, method
            assert "not offered" in (err.value.details() or "")
        with pytest.raises(grpc_lib.RpcError) as err:  # the bidirectional stream too
            list(stub.ModelStreamInfer(iter([pb.ModelInferRequest(model_name="tiny")]),
                                       timeout=10))
        assert err.value.code() == grpc_lib.StatusCode.UNIMPLEMENTED
    assert not [r for r in caplog.records if "NotImplementedError" in r.getMessage()]
    metrics = httpx.get(f"{served.url}/metrics").text
    for method, _ in calls:
        assert (f'tipforce_grpc_requests_total{{code="UNIMPLEMENTED",method="{method}"}} 1.0'
                in metrics), method


def test_http_and_grpc_agree_on_readiness(served: Served) -> None:
    with _http(served) as c, grpcclient.InferenceServerClient(served.grpc) as g:
        for name, version, ready in (("tiny", "", True), ("tiny", "1", True),
                                     ("tiny", "7", False), ("nope", "", False),
                                     ("rig", "production", True)):
            assert c.is_model_ready(name, version) is ready, (name, version)
            assert g.is_model_ready(name, version) is ready, (name, version)
    r = served.client.get("/v2/models/nope/ready")
    assert (r.status_code, r.json()["ready"]) == (404, False)


def _failures(s: Served, model: str) -> float:
    text = httpx.get(f"{s.url}/metrics").text
    found = re.findall(rf'tipforce_inference_failures_total{{code="([a-z_]+)",'
                       rf'model="{model}"}} ([0-9.]+)', text)
    return sum(float(v) for _, v in found)


def test_every_failed_infer_request_is_counted_once(served: Served) -> None:
    x = windows("tiny", 1)
    good = body(x)
    bad: list[object] = [
        b"{not json", {"inputs": []}, {"inputs": [{"name": "window"}]},
        {**good, "parameters": {"colour": "red"}}, {**good, "parameters": {"strict": "yes"}},
        body(x[:, :3]), {**good, "outputs": [{"name": "nope"}]},
        {"inputs": [{"name": "x", "shape": list(x.shape), "datatype": "FP32",
                     "data": x.ravel().tolist()}]},
        body(x * 0 + np.float32(1e30)) | {"parameters": {"context_id": 99999}},
    ]
    before = _failures(served, "tiny")
    for doc in bad:
        kwargs = {"content": doc} if isinstance(doc, bytes) else {"json": doc}
        r = served.client.post("/v2/models/tiny/infer", **kwargs)  # type: ignore[arg-type]
        assert r.status_code in (400, 404), r.text
    assert _failures(served, "tiny") - before == len(bad)
    before = _failures(served, "tiny")
    with grpcclient.InferenceServerClient(served.grpc) as g:
        short = grpcclient.InferInput("window", [1, 3, 24], "FP32")
        short.set_data_from_numpy(x[:, :3].copy())
        for params in ({"colour": "red"}, None):
            with pytest.raises(InferenceServerException):
                g.infer("tiny", [short], parameters=params)
    assert _failures(served, "tiny") - before == 2
