"""Per-client budgets that cannot be dodged (issue 33, items 3 and 4): the rate limiter keyed
on a verified key or the address, never a raw header; streams capped per key and per
anonymous address, opens per second; REST, gRPC and streams on one budget; bounded metric
labels and ``/metrics`` behind a key when reads need one."""

from __future__ import annotations

import json
import socket
import time
import uuid
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import grpc as grpclib
import httpx
import pytest
import tritonclient.grpc as grpcclient
from tritonclient.grpc import service_pb2 as pb
from tritonclient.grpc import service_pb2_grpc as pb_grpc
from tritonclient.utils import InferenceServerException
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from app.background import free_port, running
from app.budgets import Client, StreamCaps
from app.errors import RateLimitedError
from app.main import create_app
from client.stream import stream_url
from client.wire import CloseCode
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from tests.app.conftest import _keys, make_settings, register_tiny
from tests.app.served import body, windows
from tests.app.stream_helpers import STACKS, build, serving


@contextmanager
def served(database: Database, tmp_path: Path, backbone: Path,
           **overrides: object) -> Iterator[tuple[str, httpx.Client, dict[str, dict[str, str]],
                                                  int]]:
    """Serve tiny@1 over HTTP and gRPC with ``overrides``; yield url, client, keys, grpc port."""
    port = free_port()
    settings = make_settings(tmp_path, database, grpc_port=port, **overrides)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone)
    keys = _keys(database)
    with running(create_app(settings, db=database, start_jobs=False)) as url, \
            httpx.Client(base_url=url, timeout=30) as client:
        yield url, client, keys, port


# --- the rate limiter's client ---------------------------------------------------------
@pytest.mark.parametrize("scheme", ["Basic", "Bearer", "Token"])
def test_a_new_authorization_header_per_request_is_still_the_same_client(
        database: Database, tmp_path: Path, backbone_dir: Path, scheme: str) -> None:
    with served(database, tmp_path, backbone_dir, rate_limit_per_s=0.5,
                rate_limit_burst=5) as (_, c, _k, _port):
        codes = [c.get("/v2/health/live",
                       headers={"Authorization": f"{scheme} {uuid.uuid4().hex}"}).status_code
                 for _ in range(12)]
    assert codes.count(429) >= 6, codes  # the address's budget, whatever the header says


def test_a_verified_key_keeps_its_budget_while_its_address_has_none(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    with served(database, tmp_path, backbone_dir, rate_limit_per_s=0.5,
                rate_limit_burst=3) as (_, c, keys, _port):
        anonymous = [c.get("/v2/health/live").status_code for _ in range(6)]
        keyed = [c.get("/v2/health/live", headers=keys["read"]).status_code for _ in range(3)]
    assert anonymous[-1] == 429
    assert keyed == [200, 200, 200]


def test_rest_grpc_and_unimplemented_grpc_calls_share_one_budget(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    with served(database, tmp_path, backbone_dir, rate_limit_per_s=0.01,
                rate_limit_burst=4) as (_, c, _k, port):
        assert [c.get("/v2/health/live").status_code for _ in range(2)] == [200, 200]
        with grpclib.insecure_channel(f"127.0.0.1:{port}") as channel:
            stub = pb_grpc.GRPCInferenceServiceStub(channel)
            with pytest.raises(grpclib.RpcError) as err:
                stub.RepositoryModelLoad(pb.RepositoryModelLoadRequest(model_name="x"))
            assert err.value.code() == grpclib.StatusCode.UNIMPLEMENTED
        with grpcclient.InferenceServerClient(f"127.0.0.1:{port}") as g:
            assert g.is_server_live()  # the fourth: REST's two, the unimplemented one
            with pytest.raises(InferenceServerException) as exhausted:
                g.is_server_live()
        assert exhausted.value.status() == "StatusCode.RESOURCE_EXHAUSTED"
        with grpclib.insecure_channel(f"127.0.0.1:{port}") as channel:
            stub = pb_grpc.GRPCInferenceServiceStub(channel)
            with pytest.raises(grpclib.RpcError) as err:
                stub.RepositoryModelLoad(pb.RepositoryModelLoadRequest(model_name="x"))
            assert err.value.code() == grpclib.StatusCode.RESOURCE_EXHAUSTED
        assert c.get("/v2/health/live").status_code == 429


@pytest.mark.parametrize(("peer", "address"), [
    ("ipv4:127.0.0.1:53412", "127.0.0.1"), ("ipv6:[::1]:5000", "::1"),
    ("unix:/tmp/grpc.sock", "/tmp/grpc.sock")])
def test_grpc_peers_are_the_addresses_rest_sees(peer: str, address: str) -> None:
    from app.grpc.calls import address_of

    class Context:
        def peer(self) -> str:
            return peer

    assert address_of(Context()) == address  # type: ignore[arg-type]


def test_requests_in_flight_are_capped_per_client(database: Database, tmp_path: Path,
                                                  backbone_dir: Path) -> None:
    with served(database, tmp_path, backbone_dir,
                max_requests_in_flight_per_address=2) as (url, c, keys, _port):
        host, port = url.removeprefix("http://").split(":")
        head = (f"POST /v2/models/tiny/infer HTTP/1.1\r\nHost: {host}\r\n"
                "Content-Length: 100000\r\nContent-Type: application/json\r\n\r\n{").encode()
        with ExitStack() as stack:
            for _ in range(2):  # two slow bodies: both requests wait for the rest
                s = stack.enter_context(socket.create_connection((host, int(port))))
                s.sendall(head)
            time.sleep(0.3)
            r = c.get("/v2/health/live")
            assert r.status_code == 429, r.text
            assert "TIPFORCE_MAX_REQUESTS_IN_FLIGHT_PER_ADDRESS" in r.text
            assert c.get("/v2/health/live", headers=keys["read"]).status_code == 200
        time.sleep(0.3)  # the server saw both connections go
        assert c.get("/v2/health/live").status_code == 200


# --- streams -----------------------------------------------------------------------------
def _connect(url: str, *, source: str = "127.0.0.1",
             headers: dict[str, str] | None = None) -> ClientConnection:
    """Open a stream socket from ``source`` (any 127.x address reaches the loopback)."""
    ws_url = stream_url(url, "tiny")
    host, port = ws_url.split("//", 1)[1].split("/", 1)[0].split(":")
    sock = socket.create_connection((host, int(port)), source_address=(source, 0))
    return connect(ws_url, sock=sock, additional_headers=headers)


def _open(ws: ClientConnection) -> dict[str, Any]:
    ws.send(json.dumps({"type": "open"}))
    answer: dict[str, Any] = json.loads(ws.recv(timeout=10))
    return answer


def _refused(ws: ClientConnection) -> tuple[dict[str, Any], int]:
    """Open and expect the error and the close code 1013 (try again later)."""
    answer = _open(ws)
    with pytest.raises(ConnectionClosed) as closed:
        ws.recv(timeout=10)
    assert closed.value.rcvd is not None
    return answer, closed.value.rcvd.code


@pytest.mark.parametrize("ws", STACKS)
def test_an_anonymous_address_at_its_cap_locks_out_no_one_else(
        database: Database, tmp_path: Path, backbone_dir: Path, ws: str) -> None:
    senv = build(database, tmp_path, backbone_dir, max_streams_per_address=3)
    keys = _keys(database)
    with serving(senv.app, ws) as url:
        with ExitStack() as stack:
            held = [stack.enter_context(_connect(url)) for _ in range(3)]
            assert all(_open(h)["type"] == "opened" for h in held)
            with _connect(url) as extra:
                answer, code = _refused(extra)
            assert code == CloseCode.TRY_AGAIN
            assert "TIPFORCE_MAX_STREAMS_PER_ADDRESS" in answer["message"]
            # A robot with a key, and an anonymous one elsewhere, still open streams.
            with _connect(url, headers=keys["read"]) as robot:
                assert _open(robot)["type"] == "opened"
            with _connect(url, source="127.0.0.2") as other:
                assert _open(other)["type"] == "opened"
        time.sleep(0.3)  # the server sees the closes
        # A closed stream gives its slot back.
        with _connect(url) as again:
            assert _open(again)["type"] == "opened"


@pytest.mark.parametrize("ws", STACKS)
def test_sockets_without_an_open_message_are_capped_per_address(
        database: Database, tmp_path: Path, backbone_dir: Path, ws: str) -> None:
    senv = build(database, tmp_path, backbone_dir, max_pending_sockets_per_address=2)
    with serving(senv.app, ws) as url, ExitStack() as stack:
        idle = [stack.enter_context(_connect(url)) for _ in range(2)]
        time.sleep(0.2)  # both accepted and counted
        with _connect(url) as extra:
            answer = json.loads(extra.recv(timeout=10))
            with pytest.raises(ConnectionClosed) as closed:
                extra.recv(timeout=10)
        assert "TIPFORCE_MAX_PENDING_SOCKETS_PER_ADDRESS" in answer["message"]
        assert closed.value.rcvd is not None
        assert closed.value.rcvd.code == CloseCode.TRY_AGAIN
        assert _open(idle[0])["type"] == "opened"  # an opened stream is pending no more
        with _connect(url) as again:
            assert _open(again)["type"] == "opened"


def test_stream_opens_per_second_are_limited(database: Database, tmp_path: Path,
                                             backbone_dir: Path) -> None:
    senv = build(database, tmp_path, backbone_dir, stream_opens_per_s=0.01,
                 stream_open_burst=2)
    with serving(senv.app) as url:
        for _ in range(2):
            with _connect(url) as ok:
                assert _open(ok)["type"] == "opened"
        with _connect(url) as extra:
            answer, code = _refused(extra)
    assert code == CloseCode.TRY_AGAIN
    assert "TIPFORCE_STREAM_OPENS_PER_S" in answer["message"]


def test_a_stream_open_spends_the_request_budget(database: Database, tmp_path: Path,
                                                 backbone_dir: Path) -> None:
    senv = build(database, tmp_path, backbone_dir, rate_limit_per_s=0.01, rate_limit_burst=2)
    with serving(senv.app) as url:
        assert httpx.get(url + "/v2/health/live").status_code == 200
        with _connect(url) as ok:
            assert _open(ok)["type"] == "opened"
        with _connect(url) as extra:
            answer, code = _refused(extra)
        assert httpx.get(url + "/v2/health/live").status_code == 429
    assert code == CloseCode.TRY_AGAIN
    assert "TIPFORCE_RATE_LIMIT_PER_S" in answer["message"]


def test_anonymous_streams_together_leave_slots_for_keys() -> None:
    caps = StreamCaps(per_key=2, per_address=2, anonymous=3)
    for address in ("a", "a", "b"):
        caps.acquire(Client(key=None, address=address))
    with pytest.raises(RateLimitedError, match="TIPFORCE_MAX_ANONYMOUS_STREAMS"):
        caps.acquire(Client(key=None, address="c"))
    caps.release(Client(key=None, address="a"))
    caps.acquire(Client(key=None, address="c"))
    assert caps.count(Client(key=None, address="a")) == 1


def test_anonymous_ipv6_clients_are_budgeted_by_their_64_network() -> None:
    def anonymous(address: str) -> str:
        return Client(key=None, address=address).id

    assert anonymous("2001:db8:1:2::1") == anonymous("2001:db8:1:2:ffff::7")
    assert anonymous("2001:db8:1:2::1") != anonymous("2001:db8:1:3::1")
    assert anonymous("::ffff:10.0.0.1") == anonymous("10.0.0.1") == "a:10.0.0.1"
    assert anonymous("unknown") == "a:unknown"


# --- metrics -----------------------------------------------------------------------------
def test_unknown_model_names_fold_into_one_label(database: Database, tmp_path: Path,
                                                 backbone_dir: Path) -> None:
    with served(database, tmp_path, backbone_dir) as (_, c, _k, _port):
        x = windows("tiny", 1)
        names = [f"nope-{uuid.uuid4().hex[:8]}" for _ in range(20)]
        for name in names:
            assert c.post(f"/v2/models/{name}/infer", json=body(x)).status_code == 404
        assert c.post("/v2/models/tiny/infer", json=body(x)).status_code == 200
        assert c.post("/v2/models/tiny/infer", json={"inputs": []}).status_code == 400
        text = c.get("/metrics").text
    failures = [line for line in text.splitlines()
                if line.startswith("tipforce_inference_failures_total{")]
    assert not any(n in text for n in names)
    assert any('code="not_found",model="unknown"' in line for line in failures), failures
    assert any('model="tiny"' in line for line in failures), failures


def test_request_methods_outside_http_fold_into_other() -> None:
    import asyncio

    from app.metrics import MetricsMiddleware

    async def app(scope: Any, receive: Any, send: Any) -> None:
        await send({"type": "http.response.start", "status": 405, "headers": []})
        await send({"type": "http.response.body", "body": b""})

    async def send(message: Any) -> None:
        pass

    method = f"X{uuid.uuid4().hex[:8].upper()}"  # uvicorn refuses these; other servers may not
    asyncio.run(MetricsMiddleware(app)({"type": "http", "method": method, "path": "/"},
                                       None, send))  # type: ignore[arg-type]
    from app.metrics import render

    text = render()[0].decode()
    assert method not in text
    assert 'method="other"' in text


def test_metrics_need_a_key_when_reads_do(database: Database, tmp_path: Path,
                                          backbone_dir: Path) -> None:
    with served(database, tmp_path, backbone_dir, read_requires_key=True) as (_, c, keys, _p):
        assert c.get("/metrics").status_code == 401
        assert c.get("/metrics", headers=keys["read"]).status_code == 200
        assert c.get("/v2/health/live").status_code == 200  # probes stay open
