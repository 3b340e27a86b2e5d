"""Limits before work (issue 33, items 1 and 2, and the smaller findings): keys checked
before a body is read, bodies bounded while they stream in (413, never "error parsing the
body"), compressed bodies that are exactly one stream, JSON refused by its value count
before it is parsed, uploads sized from their metadata or header before decoding, plain
upload names, and gRPC's raw bytes never silently preferred over typed contents."""

from __future__ import annotations

import gzip
import json
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import tritonclient.grpc as grpcclient
from tritonclient.grpc import service_pb2 as pb
from tritonclient.grpc import service_pb2_grpc as pb_grpc

from app.background import running
from app.main import create_app
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from tests.app.builders import SURFACE, TOOL, trial, trial_bytes
from tests.app.conftest import Env, _keys, make_settings, register_tiny
from tests.app.served import (
    Served,
    body,
    served_app,  # noqa: F401  (the fixture `served`)
    windows,
)
from tests.reliability.conftest import MAX_REQUEST_BYTES
from tests.reliability.test_bad_input import adapt, csv_of, good, refused

URL = "/v2/models/tiny/infer"
BOUNDARY = "tipforce-boundary"


def _multipart_head() -> bytes:
    return (f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"trials\"; "
            "filename=\"big.csv\"\r\nContent-Type: text/csv\r\n\r\n").encode()


@contextmanager
def _serve(database: Database, tmp_path: Path, backbone: Path,
           **overrides: object) -> Iterator[Env]:
    settings = make_settings(tmp_path, database, **overrides)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone)
    keys = _keys(database)
    app = create_app(settings, db=database, start_jobs=False)
    with running(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        yield Env(app=app, client=client, url=url, db=database, settings=settings,
                  admin=keys["admin"], writer=keys["write"], reader=keys["read"])


# --- keys before bodies -----------------------------------------------------------------
def test_an_upload_without_a_key_is_refused_before_its_body_is_read(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    with _serve(database, tmp_path, backbone_dir) as env:  # the default 64 MiB limit
        _refused_before_the_body(env.url)


def _refused_before_the_body(url: str) -> None:
    host, port = url.removeprefix("http://").split(":")
    declared = 30 * 1024 * 1024  # under the 64 MiB limit: only the missing key refuses it
    head = (f"POST /adaptations HTTP/1.1\r\nHost: {host}\r\nContent-Length: {declared}\r\n"
            f"Content-Type: multipart/form-data; boundary={BOUNDARY}\r\n\r\n").encode()
    with socket.create_connection((host, int(port)), timeout=10) as s:
        s.sendall(head + _multipart_head() + b"0" * 1024)  # 1 KiB of the 30 MiB
        start = time.monotonic()
        answer = s.recv(65536)
    assert answer.startswith(b"HTTP/1.1 401"), answer[:200]
    assert time.monotonic() - start < 5
    assert b"API key" in answer


def _chunks(total: int) -> Iterator[bytes]:
    yield _multipart_head()
    sent = 0
    while sent < total:
        yield b"0" * 65536
        sent += 65536


def test_a_chunked_upload_over_the_limit_is_a_413(renv: Env) -> None:
    headers = {"Content-Type": f"multipart/form-data; boundary={BOUNDARY}"}
    r = renv.client.post("/adaptations", content=_chunks(3 * MAX_REQUEST_BYTES),
                         headers={**headers, **renv.writer})
    refused(renv, r, 413, "TIPFORCE_MAX_REQUEST_BYTES")
    assert r.headers["connection"] == "close"  # the rest of the body is not read
    r = renv.client.post("/adaptations", content=_chunks(3 * MAX_REQUEST_BYTES),
                         headers=headers)
    assert r.status_code == 401, r.text
    assert r.headers["connection"] == "close"


def test_a_read_key_on_a_write_route_is_refused_before_the_body(renv: Env) -> None:
    headers = {"Content-Type": f"multipart/form-data; boundary={BOUNDARY}", **renv.reader}
    r = renv.client.post("/adaptations", content=_chunks(3 * MAX_REQUEST_BYTES),
                         headers=headers)
    assert r.status_code == 403, r.text  # not 413: the scope decided before any byte


def test_a_refusal_before_the_body_carries_the_cors_headers(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    origin = "https://lab.example"
    with _serve(database, tmp_path, backbone_dir, cors_origins=[origin]) as env:
        r = env.client.post("/adaptations", content=_chunks(1024 * 1024), headers={
            "Origin": origin, "Content-Type": f"multipart/form-data; boundary={BOUNDARY}"})
    assert r.status_code == 401
    assert r.headers["access-control-allow-origin"] == origin  # a browser can read why


# --- compressed and JSON bodies ---------------------------------------------------------
def _gzip_post(s: Served, data: bytes) -> httpx.Response:
    return s.client.post(URL, content=data, headers={"Content-Encoding": "gzip",
                                                     "Content-Type": "application/json"})


def test_gzip_with_trailing_garbage_or_a_second_member_is_a_400(served: Served) -> None:
    raw = json.dumps(body(windows("tiny", 1))).encode()
    assert _gzip_post(served, gzip.compress(raw)).status_code == 200
    r = _gzip_post(served, gzip.compress(raw) + b"garbage")
    assert r.status_code == 400, r.text
    assert "follow the end of the gzip stream" in r.json()["error"]
    r = _gzip_post(served, gzip.compress(raw) + gzip.compress(b"{}"))
    assert r.status_code == 400, r.text
    assert "several members" in r.json()["error"]


def test_json_of_too_many_values_is_refused_before_parsing(
        database: Database, tmp_path: Path, backbone_dir: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    from app.schemas.oip import InferenceRequest

    settings = make_settings(tmp_path, database, max_infer_values=10_000)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    parsed: list[int] = []
    real = InferenceRequest.model_validate_json

    def spy(data: Any, **kwargs: Any) -> InferenceRequest:
        parsed.append(len(data))
        return real(data, **kwargs)

    monkeypatch.setattr(InferenceRequest, "model_validate_json", spy)
    bomb = (b'{"inputs": [{"name": "window", "shape": [1, 100000, 24], "datatype": "FP32", '
            b'"data": [' + b"0," * 2_399_999 + b'0]}]}')
    with running(create_app(settings, db=database, start_jobs=False)) as url, \
            httpx.Client(base_url=url, timeout=30) as c:
        r = c.post(URL, content=gzip.compress(bomb),
                   headers={"Content-Encoding": "gzip", "Content-Type": "application/json"})
        assert r.status_code == 413, r.text
        assert "TIPFORCE_MAX_INFER_VALUES" in r.json()["error"]
        assert parsed == []
        live = c.get("/v2/health/live")
        assert live.status_code == 200


def test_json_values_are_counted_while_the_body_streams_in(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    with _serve(database, tmp_path, backbone_dir, max_infer_values=10_000) as env:
        host, port = env.url.removeprefix("http://").split(":")
        declared = 40 * 1024 * 1024  # under the 64 MiB limit; 1 MiB of it is sent
        head = (f"POST {URL} HTTP/1.1\r\nHost: {host}\r\nContent-Length: {declared}\r\n"
                "Content-Type: application/json\r\n\r\n").encode()
        with socket.create_connection((host, int(port)), timeout=10) as s:
            s.sendall(head + b'{"inputs": [{"name": "window", "data": [' + b"0," * 524_288)
            answer = s.recv(65536)
    assert answer.startswith(b"HTTP/1.1 413"), answer[:200]
    assert b"TIPFORCE_MAX_INFER_VALUES" in answer


def test_large_json_bodies_are_parsed_off_the_event_loop(
        served: Served, monkeypatch: pytest.MonkeyPatch) -> None:
    import asyncio

    from app.routes import oip as route

    on_loop: list[bool] = []
    real = route._parse_raw

    def spy(*args: Any) -> Any:
        try:
            asyncio.get_running_loop()
            on_loop.append(True)
        except RuntimeError:  # a worker thread: no loop runs here
            on_loop.append(False)
        return real(*args)

    monkeypatch.setattr(route, "_parse_raw", spy)
    small = served.client.post(URL, json=body(windows("tiny", 1)))
    big = served.client.post(URL, json=body(windows("tiny", 200)))  # ~1 MB of JSON
    assert small.status_code == big.status_code == 200, big.text
    assert on_loop == [True, False]  # a small body stays inline; a large one is not


def test_binary_tensor_bytes_are_bounded_by_the_value_limit(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    header = json.dumps({"inputs": [{"name": "window", "shape": [1, 64, 24],
                                     "datatype": "FP32",
                                     "parameters": {"binary_data_size": 400_000}}]}).encode()
    with _serve(database, tmp_path, backbone_dir, max_infer_values=1000) as env:
        r = env.client.post(URL, content=header + b"\0" * 400_000, headers={
            "Inference-Header-Content-Length": str(len(header)),
            "Content-Type": "application/octet-stream"})
    assert r.status_code == 413, r.text  # 1,000 FP64 values are 8,000 bytes at most
    assert "TIPFORCE_MAX_INFER_VALUES" in r.json()["error"]


# --- uploads ----------------------------------------------------------------------------
@pytest.fixture
def small_rows(database: Database, tmp_path: Path, backbone_dir: Path) -> Iterator[Env]:
    """A served app whose trials may have at most 100 rows."""
    with _serve(database, tmp_path, backbone_dir, max_rows_per_trial=100) as env:
        yield env


def test_parquet_rows_are_counted_from_the_footer_before_decoding(
        small_rows: Env, monkeypatch: pytest.MonkeyPatch) -> None:
    import pyarrow.parquet as pq

    decoded: list[object] = []
    real = pq.read_table
    monkeypatch.setattr(pq, "read_table", lambda *a, **k: decoded.append(a) or real(*a, **k))
    r = adapt(small_rows, [("long.parquet", trial_bytes(trial(12)))])
    refused(small_rows, r, 413, "long.parquet", "rows exceed the limit of 100")
    assert decoded == []


def test_csv_rows_and_columns_are_counted_before_decoding(
        small_rows: Env, monkeypatch: pytest.MonkeyPatch) -> None:
    import pandas as pd

    decoded: list[object] = []
    real = pd.read_csv
    monkeypatch.setattr(pd, "read_csv", lambda *a, **k: decoded.append(a) or real(*a, **k))
    r = adapt(small_rows, [("long.csv", csv_of(good()))])
    refused(small_rows, r, 413, "long.csv", "rows exceed the limit of 100")
    wide = ",".join(f"c{i}" for i in range(100_000)).encode() + b"\n" + b"0," * 99_999 + b"0\n"
    r = adapt(small_rows, [("wide.csv", wide)])
    refused(small_rows, r, 422, "wide.csv", "100000 columns")
    assert decoded == []


@pytest.mark.parametrize("name", ["trial_\u202egpj.parquet", "a\u200bb.parquet",
                                  "x\u2066y\u2069.parquet"])
def test_upload_names_with_control_or_format_characters_are_refused(renv: Env,
                                                                    name: str) -> None:
    r = adapt(renv, [(name, trial_bytes(trial(12)))], surface=SURFACE, tool=TOOL)
    refused(renv, r, 422, "control or format characters")


# --- gRPC -------------------------------------------------------------------------------
def test_grpc_raw_bytes_with_typed_contents_is_invalid_argument(served: Served) -> None:
    import grpc as grpclib

    x = windows("tiny", 1)
    tensor = pb.ModelInferRequest.InferInputTensor(name="window", datatype="FP32",
                                                   shape=list(x.shape))
    tensor.contents.fp32_contents.extend(np.zeros(x.size, np.float32).tolist())
    request = pb.ModelInferRequest(model_name="tiny", inputs=[tensor],
                                   raw_input_contents=[x.astype("<f4").tobytes()])
    with grpclib.insecure_channel(served.grpc) as channel, \
            pytest.raises(grpclib.RpcError) as err:
        pb_grpc.GRPCInferenceServiceStub(channel).ModelInfer(request)
    assert err.value.code() == grpclib.StatusCode.INVALID_ARGUMENT
    assert "raw_input_contents" in (err.value.details() or "")
    with grpcclient.InferenceServerClient(served.grpc) as c:  # raw alone still serves
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        assert c.infer("tiny", [inp]).as_numpy("force_n") is not None
