"""The OIP binary tensor extension over raw HTTP: request and response framing, the same
checks and limits as JSON, and errors that name the input and the byte counts."""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from app.background import running
from app.main import create_app
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from tests.app.conftest import Env, make_settings, register_tiny
from tests.app.test_oip import infer_body, windows

URL = "/v2/models/tiny/infer"
HEADER = "Inference-Header-Content-Length"


def binary_request(x: np.ndarray, *, datatype: str = "FP32", pad: int = 0,
                   **parameters: object) -> tuple[bytes, dict[str, str]]:
    """Return (body, headers) of a binary-tensor request; ``pad`` spaces shift the bytes."""
    raw = x.astype("<f4" if datatype == "FP32" else "<f8").tobytes()
    doc: dict[str, object] = {"inputs": [{"name": "window", "shape": list(x.shape),
                                          "datatype": datatype,
                                          "parameters": {"binary_data_size": len(raw)}}]}
    if parameters:
        doc["parameters"] = parameters
    header = json.dumps(doc).encode() + b" " * pad
    return header + raw, {HEADER: str(len(header)), "Content-Type": "application/octet-stream"}


def split_response(r: httpx.Response) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Return the JSON header and each output's values (binary or JSON)."""
    n = int(r.headers[HEADER])
    doc = json.loads(r.content[:n])
    offset, values = n, {}
    for out in doc["outputs"]:
        size = (out.get("parameters") or {}).get("binary_data_size")
        if size is None:
            values[out["name"]] = np.asarray(out["data"], np.float32)
        else:
            values[out["name"]] = np.frombuffer(r.content[offset:offset + size], "<f4")
            offset += size
    assert offset == len(r.content)
    return doc, values


def json_answer(env: Env, x: np.ndarray) -> np.ndarray:
    r = env.client.post(URL, json=infer_body(x))
    assert r.status_code == 200, r.text
    return np.asarray(r.json()["outputs"][0]["data"], np.float32)


@pytest.mark.parametrize("pad", [0, 1, 3])
def test_binary_request_matches_json_at_any_alignment(env: Env, pad: int) -> None:
    x = windows(3).astype(np.float32)
    body, headers = binary_request(x, pad=pad)
    r = env.client.post(URL, content=body, headers=headers)
    assert r.status_code == 200, r.text
    assert HEADER not in r.headers  # no binary output was asked for: plain JSON
    assert r.headers["content-type"] == "application/json"
    np.testing.assert_array_equal(np.asarray(r.json()["outputs"][0]["data"], np.float32),
                                  json_answer(env, x))


def test_binary_response_for_all_outputs_or_one(env: Env) -> None:
    x = windows(4).astype(np.float32)
    body, headers = binary_request(x, binary_data_output=True)
    r = env.client.post(URL, content=body, headers=headers)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/octet-stream"
    doc, values = split_response(r)
    assert [o["parameters"] for o in doc["outputs"]] == [{"binary_data_size": 16}] * 2
    np.testing.assert_array_equal(values["force_adc"], json_answer(env, x))

    # JSON request, one output as binary and one as JSON, to the versioned route.
    doc_in = infer_body(x)
    doc_in["outputs"] = [{"name": "force_n", "parameters": {"binary_data": True}},
                         {"name": "force_adc"}]
    r = env.client.post("/v2/models/tiny/versions/1/infer", json=doc_in)
    doc, values = split_response(r)
    assert [o["name"] for o in doc["outputs"]] == ["force_n", "force_adc"]
    assert "data" in doc["outputs"][1]
    np.testing.assert_allclose(values["force_n"], values["force_adc"] / 120.0, rtol=1e-5)


def test_fp64_and_gzip_binary_requests(env: Env) -> None:
    x = windows(2).astype(np.float32)
    body, headers = binary_request(x.astype(np.float64), datatype="FP64")
    r = env.client.post(URL, content=body, headers=headers)
    assert r.status_code == 200, r.text
    np.testing.assert_array_equal(np.asarray(r.json()["outputs"][0]["data"], np.float32),
                                  json_answer(env, x))
    body, headers = binary_request(x)
    r = env.client.post(URL, content=gzip.compress(body),
                        headers={**headers, "Content-Encoding": "gzip"})
    assert r.status_code == 200, r.text
    r = env.client.post(URL, content=b"not gzip", headers={**headers, "Content-Encoding": "gzip"})
    assert r.status_code == 400
    assert "corrupt" in r.json()["error"]


def _with_header(doc: dict[str, object], raw: bytes,
                 header: str | None = None) -> tuple[bytes, dict[str, str]]:
    text = json.dumps(doc).encode()
    return text + raw, {HEADER: header if header is not None else str(len(text))}


def test_binary_errors_name_the_input_and_the_byte_counts(env: Env) -> None:
    x = windows(2).astype(np.float32)
    raw = x.tobytes()
    inp = {"name": "window", "shape": [2, x.shape[1] + 1, 24], "datatype": "FP32",
           "parameters": {"binary_data_size": len(raw)}}
    need = 2 * (x.shape[1] + 1) * 24 * 4
    cases: list[tuple[tuple[bytes, dict[str, str]], str]] = [
        (_with_header({"inputs": [inp]}, raw),
         f"input 'window' with shape [2, {x.shape[1] + 1}, 24] and datatype FP32 needs "
         f"{need} bytes, got {len(raw)}"),
        (_with_header({"inputs": [{**inp, "shape": list(x.shape),
                                   "parameters": {"binary_data_size": len(raw) - 4}}]}, raw),
         f"declares binary_data_size {len(raw) - 4} but {len(raw)} bytes follow"),
        (_with_header({"inputs": [{**inp, "shape": list(x.shape)}]}, raw, header="x1"),
         f"{HEADER} must be"),
        (_with_header({"inputs": [{**inp, "shape": list(x.shape)}]}, raw,
                      header=str(10**9)), f"{HEADER} must be"),
        ((json.dumps({"inputs": [{**inp, "shape": list(x.shape)}]}).encode(), {}),
         f"no {HEADER} header"),
        (_with_header({"inputs": [{"name": "window", "shape": list(x.shape),
                                   "datatype": "FP32", "data": x.reshape(-1).tolist()}]}, raw),
         "no parameters.binary_data_size"),
        (_with_header({"inputs": [{**inp, "shape": list(x.shape), "datatype": "INT32"}]}, raw),
         "datatype"),
        (_with_header({"inputs": [{**inp, "shape": list(x.shape),
                                   "parameters": {"binary_data_size": -1}}]}, raw),
         "binary_data_size must be a byte count"),
        (_with_header({"inputs": [{**inp, "shape": list(x.shape)}],
                       "parameters": {"binary_data_output": "yes"}}, raw),
         "binary_data_output"),
    ]
    for (body, headers), fragment in cases:
        r = env.client.post(URL, content=body, headers=headers)
        assert r.status_code == 400, (fragment, r.text)
        assert fragment in r.json()["error"], r.json()
    bad = x.copy()
    bad[1, 5, 7] = np.nan
    body, headers = binary_request(bad)
    r = env.client.post(URL, content=body, headers=headers)
    assert r.status_code == 400
    assert "window 1, sample 5" in r.json()["error"]


def test_binary_requests_obey_the_same_limits(database: Database, tmp_path: Path,
                                              backbone_dir: Path) -> None:
    settings = make_settings(tmp_path, database, max_request_bytes=64 * 1024,
                             max_infer_batch=4)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    with running(create_app(settings, db=database)) as url, httpx.Client(base_url=url) as c:
        x = np.zeros((5, 64, 24), np.float32)  # 30 KiB: under the body limit, over the batch
        r = c.post(URL, content=binary_request(x)[0], headers=binary_request(x)[1])
        assert r.status_code == 400
        assert "batch of 5 windows" in r.json()["error"]
        x = np.zeros((4, 200, 24), np.float32)  # 75 KiB: over the body limit
        r = c.post(URL, content=binary_request(x)[0], headers=binary_request(x)[1])
        assert r.status_code == 413
        bomb = gzip.compress(b" " * (200 * 1024))  # small on the wire, over the limit inflated
        r = c.post(URL, content=bomb, headers={HEADER: "0", "Content-Encoding": "gzip"})
        assert r.status_code == 413
