"""Triton's own clients against a real server: ``tritonclient.http`` with its default
options (binary tensors on) and ``tritonclient.grpc``, over loopback.

These sit beside the httpx tests of tests/app/test_oip.py: they check that the server
speaks the Open Inference Protocol as a third-party implementation reads it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import tritonclient.grpc as grpcclient
import tritonclient.http as httpclient
from tritonclient.utils import InferenceServerException

from app.background import free_port, running
from app.main import create_app
from registry.artifacts import LocalArtifactStore
from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision
from registry.db import Database
from registry.models.service import resolve_model
from runtime.artifacts import SPEC_FILE, load_spec
from tests.app.builders import SURFACE, TOOL
from tests.app.conftest import BACKENDS, _keys, make_settings, register_tiny
from tests.app.test_oip import windows

MODEL = "tiny"


@dataclass
class Served:
    """A running server with HTTP and gRPC, two versions and one adapted context."""

    http: str  # host:port, as tritonclient takes it
    grpc: str
    key: dict[str, str]  # a read key, as headers / metadata
    app: object
    context_id: int


def _upload_v2(url: str, admin: dict[str, str], backbone: Path) -> None:
    spec = load_spec(backbone)
    names = [SPEC_FILE, spec.head_file, *(g.file for g in spec.graphs.values())]
    files = [("files", (n, (backbone / n).read_bytes(), "application/octet-stream"))
             for n in names]
    r = httpx.post(f"{url}/models/{MODEL}/versions", headers=admin, files=files, timeout=60,
                   data={"metadata": '{"data_digest": "' + "1" * 64 + '"}', "alias": "staging"})
    assert r.status_code == 201, r.text


def _seed_context(db: Database) -> int:
    with db.write() as session:
        v = resolve_model(session=session, ref=f"{MODEL}@1")
        ctx = add_revision(session=session, model_version_id=v.id, surface=SURFACE, tool=TOOL,
                           new=NewRevision(z=tuple(np.linspace(-0.8, 0.8, 8))),
                           created_by="tests")
    return ctx.id


@pytest.fixture
def served(database: Database, tmp_path: Path, backbone_dir: Path) -> Iterator[Served]:
    """Serve the tiny model (v1 = production, v2 = staging) with reads that need a key."""
    settings = make_settings(tmp_path, database, grpc_port=free_port(), read_requires_key=True)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    keys = _keys(database)
    cid = _seed_context(database)
    app = create_app(settings, db=database)
    with running(app) as url:
        _upload_v2(url, keys["admin"], backbone_dir)
        yield Served(http=url.removeprefix("http://"), key=keys["read"], app=app,
                     grpc=f"127.0.0.1:{settings.grpc_port}", context_id=cid)


def _direct(served: Served, x: np.ndarray, *, context: bool) -> np.ndarray:
    """Return ONNX Runtime's answer for version 1, baseline or the seeded context."""
    inference = served.app.state.services.inference  # type: ignore[attr-defined]
    loaded = inference.loaded(MODEL, "1")
    params = loaded.baseline()
    if context:
        from app.serving.infer import ContextChoice

        ctx = inference.context(loaded.version, ContextChoice(surface=SURFACE, tool=TOOL))
        params = loaded.context(ctx)
    out: np.ndarray = loaded.predict(x.astype(np.float32), params)
    return out


def _grpc_headers(served: Served) -> dict[str, str]:
    return {k.lower(): v for k, v in served.key.items()}


def test_http_client_health_metadata_ready_versions_and_aliases(served: Served) -> None:
    with httpclient.InferenceServerClient(served.http) as c:
        assert c.is_server_live()
        assert c.is_server_ready()
        meta = c.get_server_metadata()
        assert meta["name"] == "tipforce"
        assert "binary_tensor_data" in meta["extensions"]
        # Unversioned: @production (issue 31's version policy); "latest": the newest ready.
        for name, version, expected in ((MODEL, "", "1"), (MODEL, "latest", "2"),
                                        (MODEL, "1", "1"),
                                        (MODEL, "production", "1"), (MODEL, "staging", "2"),
                                        (f"{MODEL}@production", "", "1")):
            m = c.get_model_metadata(name, version, headers=served.key)
            assert m["versions"] == [expected], (name, version, m)
            assert m["inputs"] == [{"name": "window", "datatype": "FP32",
                                    "shape": [-1, -1, 24]}]
            assert c.is_model_ready(name, version, headers=served.key)
        with pytest.raises(InferenceServerException) as err:
            c.get_model_metadata("nope", headers=served.key)
        assert err.value.status() == "404"


def test_http_client_default_binary_infer_with_context_matches_runtime(served: Served) -> None:
    x = windows(4).astype(np.float32)
    with httpclient.InferenceServerClient(served.http) as c:
        inp = httpclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)  # binary_data=True: the default the issue reported
        res = c.infer(f"{MODEL}@production", [inp], headers=served.key,
                      parameters={"surface": SURFACE, "tool": TOOL}, request_id="q1")
        body = res.get_response()
        assert body["model_version"] == "1"
        assert body["id"] == "q1"
        assert body["parameters"]["context"] == "adapted"
        assert body["parameters"]["context_id"] == served.context_id
        assert all(o["parameters"]["binary_data_size"] == 4 * len(x) for o in body["outputs"])
        adapted = res.as_numpy("force_adc")
        assert adapted.dtype == np.float32
        np.testing.assert_allclose(adapted, _direct(served, x, context=True), rtol=1e-5)
        baseline = _direct(served, x, context=False)
        assert not np.allclose(adapted, baseline)  # the context changed the answer

        # One output asked for as JSON, the other as binary; version given by alias.
        outs = [httpclient.InferRequestedOutput("force_adc", binary_data=False),
                httpclient.InferRequestedOutput("force_n")]
        res = c.infer(MODEL, [inp], model_version="production", outputs=outs,
                      headers=served.key)
        by_name = {o["name"]: o for o in res.get_response()["outputs"]}
        assert "data" in by_name["force_adc"]
        assert by_name["force_n"]["parameters"]["binary_data_size"] == 4 * len(x)
        np.testing.assert_allclose(res.as_numpy("force_adc"), baseline, rtol=1e-5)
        np.testing.assert_allclose(res.as_numpy("force_n"), baseline / 120.0, rtol=1e-4)

        res = c.infer(MODEL, [inp], model_version="staging", headers=served.key)
        assert res.get_response()["model_version"] == "2"

        for algorithm in ("gzip", "deflate"):  # the client's request compression
            res = c.infer(MODEL, [inp], model_version="1", headers=served.key,
                          request_compression_algorithm=algorithm)
            np.testing.assert_allclose(res.as_numpy("force_adc"), baseline, rtol=1e-5)


def test_http_client_errors(served: Served) -> None:
    x = windows(2).astype(np.float32)
    with httpclient.InferenceServerClient(served.http) as c:
        bad = httpclient.InferInput("window", [2, x.shape[1], 23], "FP32")
        bad.set_data_from_numpy(x[:, :, :23].copy())
        with pytest.raises(InferenceServerException) as err:
            c.infer(MODEL, [bad], headers=served.key)
        assert err.value.status() == "400"
        assert "[B, T, 24]" in err.value.message()

        inp = httpclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        with pytest.raises(InferenceServerException) as err:
            c.infer("nope", [inp], headers=served.key)
        assert err.value.status() == "404"
        with pytest.raises(InferenceServerException) as err:
            c.infer(MODEL, [inp])  # no key, and reads need one here
        assert err.value.status() == "401"
        with pytest.raises(InferenceServerException) as err:
            c.infer(MODEL, [inp], headers=served.key, parameters={"surface": "steel"})
        assert "both surface and tool" in err.value.message()


def test_grpc_client_health_metadata_ready_versions_and_aliases(served: Served) -> None:
    headers = _grpc_headers(served)
    with grpcclient.InferenceServerClient(served.grpc) as c:
        assert c.is_server_live()
        assert c.is_server_ready()
        meta = c.get_server_metadata(as_json=True)
        assert meta["name"] == "tipforce"
        for name, version, expected in ((MODEL, "", "1"), (MODEL, "latest", "2"),
                                        (MODEL, "1", "1"),
                                        (MODEL, "production", "1"), (MODEL, "staging", "2"),
                                        (f"{MODEL}@staging", "", "2")):
            m = c.get_model_metadata(name, version, headers=headers, as_json=True)
            assert m["versions"] == [expected], (name, version, m)
            assert m["platform"] == "onnx_onnxv1"
            assert m["inputs"] == [{"name": "window", "datatype": "FP32",
                                    "shape": ["-1", "-1", "24"]}]  # int64 as JSON strings
            assert [o["name"] for o in m["outputs"]] == ["force_adc", "force_n"]
            assert c.is_model_ready(name, version, headers=headers)
        with pytest.raises(InferenceServerException) as err:
            c.get_model_metadata(MODEL, "7", headers=headers)
        assert err.value.status() == "StatusCode.NOT_FOUND"


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_grpc_client_infer_with_context_matches_runtime(served: Served) -> None:
    x = windows(3).astype(np.float32)
    headers = _grpc_headers(served)
    with grpcclient.InferenceServerClient(served.grpc) as c:
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        res = c.infer(MODEL, [inp], model_version="1", headers=headers, request_id="g1",
                      parameters={"context_id": served.context_id})
        response = res.get_response(as_json=True)
        assert response["model_version"] == "1"
        assert response["id"] == "g1"
        assert response["parameters"]["context"] == {"string_param": "adapted"}
        adc = res.as_numpy("force_adc")
        np.testing.assert_allclose(adc, _direct(served, x, context=True), rtol=1e-5)

        res = c.infer(f"{MODEL}@production", [inp], headers=headers,
                      outputs=[grpcclient.InferRequestedOutput("force_n")])
        assert [o.name for o in res.get_response().outputs] == ["force_n"]
        np.testing.assert_allclose(res.as_numpy("force_n"),
                                   _direct(served, x, context=False) / 120.0, rtol=1e-4)
        res = c.infer(MODEL, [inp], model_version="staging", headers=headers)
        assert res.get_response().model_version == "2"


def test_grpc_client_errors_map_to_status_codes(served: Served) -> None:
    x = windows(2).astype(np.float32)
    headers = _grpc_headers(served)
    inp = grpcclient.InferInput("window", list(x.shape), "FP32")
    inp.set_data_from_numpy(x)
    bad = grpcclient.InferInput("window", [2, x.shape[1], 23], "FP32")
    bad.set_data_from_numpy(x[:, :, :23].copy())
    cases: list[tuple[dict[str, Any], str, str]] = [
        ({"model_name": MODEL, "inputs": [bad], "headers": headers}, "INVALID_ARGUMENT",
         "[B, T, 24]"),
        ({"model_name": "nope", "inputs": [inp], "headers": headers}, "NOT_FOUND", "nope"),
        ({"model_name": MODEL, "inputs": [inp]}, "UNAUTHENTICATED", "API key"),
        ({"model_name": MODEL, "inputs": [inp], "headers": {"authorization": "Bearer tfk_x"}},
         "UNAUTHENTICATED", ""),
        ({"model_name": MODEL, "inputs": [inp], "headers": headers,
          "parameters": {"context_id": 99999}}, "NOT_FOUND", "99999"),
        ({"model_name": MODEL, "inputs": [inp], "headers": headers,
          "parameters": {"colour": "red"}}, "INVALID_ARGUMENT", "unknown request parameter"),
    ]
    with grpcclient.InferenceServerClient(served.grpc) as c:
        for kwargs, status, fragment in cases:
            with pytest.raises(InferenceServerException) as err:
                c.infer(**kwargs)
            assert err.value.status() == f"StatusCode.{status}", (kwargs, err.value)
            assert fragment in (err.value.message() or ""), err.value
    # Reads need a key on this server, /metrics included (issue 33).
    metrics = httpx.get(f"http://{served.http}/metrics", headers=headers).text
    assert 'tipforce_grpc_requests_total{code="NOT_FOUND",method="ModelInfer"}' in metrics
    assert 'tipforce_inference_failures_total{code="invalid",model="tiny"}' in metrics


def test_grpc_typed_contents_and_raw_byte_count_errors(served: Served) -> None:
    """Clients that send ``contents.fp32_contents`` (not raw bytes) get the same answer."""
    import grpc
    from tritonclient.grpc import service_pb2 as pb
    from tritonclient.grpc import service_pb2_grpc as pb_grpc

    x = windows(2).astype(np.float32)
    metadata = tuple(_grpc_headers(served).items())
    typed = pb.ModelInferRequest(model_name=MODEL, model_version="1")
    tensor = typed.inputs.add(name="window", datatype="FP32", shape=list(x.shape))
    tensor.contents.fp32_contents.extend(x.reshape(-1).tolist())
    raw = pb.ModelInferRequest(model_name=MODEL, model_version="1",
                               raw_input_contents=[x.tobytes()[:-4]])
    raw.inputs.add(name="window", datatype="FP32", shape=list(x.shape))
    with grpc.insecure_channel(served.grpc) as channel:
        infer = pb_grpc.GRPCInferenceServiceStub(channel).ModelInfer
        answer = infer(typed, metadata=metadata)
        np.testing.assert_allclose(np.frombuffer(answer.raw_output_contents[0], "<f4"),
                                   _direct(served, x, context=False), rtol=1e-5)
        with pytest.raises(grpc.RpcError) as err:
            infer(raw, metadata=metadata)
        assert err.value.code() == grpc.StatusCode.INVALID_ARGUMENT
        need = x.size * 4
        assert f"needs {need} bytes, got {need - 4}" in (err.value.details() or "")
