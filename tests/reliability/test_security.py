"""Keys hashed at rest and compared in constant time, scopes on every mutating route,
CORS closed by default, no secret in the logs."""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.routing import APIRoute, APIWebSocketRoute
from starlette.routing import BaseRoute

from registry.keys.service import parse_token
from tests.app.conftest import Env
from tests.reliability.state import rows

MUTATING = {"POST", "PUT", "PATCH", "DELETE"}
#: POST routes that only read (inference computes, it stores nothing): they need "read".
#: POSTs that change nothing stored: inference, and the dashboard's sign-in (it checks a
#: key and sets a cookie; tests/app/test_dashboard.py covers it), Triton's repository index.
READ_ONLY_POSTS = {"/v2/models/{name}/infer", "/v2/models/{name}/versions/{version}/infer",
                   "/dashboard/login", "/v2/repository/index"}
#: WebSocket routes and the scope they need: streaming is inference, a read.
WEBSOCKETS = {"/v2/models/{name}/stream": "read"}


def _token(env: Env, who: str = "writer") -> str:
    header: dict[str, str] = getattr(env, who)
    return header["Authorization"].split()[1]


def test_keys_are_stored_as_hashes_only(renv: Env, tmp_path: Path) -> None:
    tokens = [_token(renv, w) for w in ("admin", "writer", "reader")]
    assert renv.client.get("/models", headers=renv.reader).status_code == 200
    dump = json.dumps(rows(renv.db), default=str)
    raw = b"".join(p.read_bytes() for p in tmp_path.rglob("*.db*") if p.is_file())
    for token in tokens:
        secret = parse_token(token).secret
        assert len(secret) >= 40  # the whole 256-bit secret, never a short fragment of it
        assert token not in dump
        assert secret not in dump
        assert secret.encode() not in raw
    hashes = [r[-1] for r in rows(renv.db)["api_keys"]]
    assert hashes  # the table holds something: sha256 hex digests
    key_rows = rows(renv.db)["api_keys"]
    assert all(any(isinstance(v, str) and re.fullmatch(r"[0-9a-f]{64}", v) for v in r)
               for r in key_rows)


def test_tokens_are_compared_in_constant_time(renv: Env, monkeypatch: pytest.MonkeyPatch) -> None:
    import hmac

    calls: list[tuple[str, str]] = []
    real = hmac.compare_digest

    def spy(a: str, b: str) -> bool:
        calls.append((a, b))
        return bool(real(a, b))

    monkeypatch.setattr("registry.keys.service.hmac.compare_digest", spy)
    token = _token(renv)
    wrong = token[:-4] + ("AAAA" if not token.endswith("AAAA") else "BBBB")
    assert renv.client.post("/contexts/1/retire",
                            headers={"Authorization": f"Bearer {wrong}"}).status_code == 401
    assert renv.client.post("/contexts/1/retire",
                            headers={"Authorization": f"Bearer {token}"}).status_code == 404
    assert len(calls) >= 2  # both the wrong and the right token went through compare_digest
    assert all(len(a) == len(b) == 64 for a, b in calls)  # digests, never raw tokens


def walk(routes: list[BaseRoute]) -> Iterator[BaseRoute]:
    """Yield every route, descending into included routers (FastAPI ≥ 0.16x keeps them)."""
    for route in routes:
        inner = getattr(route, "original_router", None)
        if inner is not None:  # the app's routers carry their prefix in their routes
            yield from walk(inner.routes)
        else:
            yield route


def _path(route: APIRoute) -> str:
    return re.sub(r"\{[^}]+\}", "1", route.path)


def test_every_mutating_route_refuses_no_key_and_a_read_key(renv: Env) -> None:
    checked = []
    sockets = []
    for route in walk(renv.app.routes):
        if isinstance(route, APIWebSocketRoute):
            sockets.append(route.path)
            assert route.path in WEBSOCKETS, f"new WebSocket route {route.path}: classify it"
            continue
        if not isinstance(route, APIRoute):
            continue
        for method in sorted((route.methods or set()) & MUTATING):
            if route.path in READ_ONLY_POSTS:
                continue
            for headers, status in (({}, 401), (renv.reader, 403)):
                r = renv.client.request(method, _path(route), headers=headers)
                assert r.status_code == status, (method, route.path, r.status_code, r.text)
            checked.append(f"{method} {route.path}")
    assert len(checked) >= 7, checked
    assert sockets == list(WEBSOCKETS)


def test_the_stream_needs_a_key_when_reads_do(database: object, tmp_path: Path,
                                              backbone_dir: Path) -> None:
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    from client.wire import CloseCode
    from registry.db import Database
    from tests.app.stream_helpers import build, serving

    assert isinstance(database, Database)
    senv = build(database, tmp_path, backbone_dir, read_requires_key=True)
    with serving(senv.app) as url, connect(url.replace("http", "ws") + "/v2/models/tiny/stream"
                                           ) as ws:
        ws.send(json.dumps({"type": "open", "surface": "steel", "tool": "hard"}))
        err = json.loads(ws.recv(timeout=10))
        assert err["type"] == "error", err
        assert "API key" in err["message"], err
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=10)
    assert closed.value.rcvd is not None
    assert closed.value.rcvd.code == CloseCode.POLICY


def test_cors_is_closed_by_default(renv: Env) -> None:
    origin = {"Origin": "https://evil.example"}
    r = renv.client.get("/models", headers=origin)
    assert r.status_code == 200
    assert "access-control-allow-origin" not in r.headers
    pre = renv.client.options("/adaptations", headers={
        **origin, "Access-Control-Request-Method": "POST",
        "Access-Control-Request-Headers": "authorization"})
    assert "access-control-allow-origin" not in pre.headers
    assert pre.status_code >= 400


def test_no_secret_in_the_logs(renv: Env, caplog: pytest.LogCaptureFixture,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner

    from app.cli import build

    caplog.set_level(logging.DEBUG)
    monkeypatch.setenv("TIPFORCE_DATABASE_URL", renv.settings.database_url)
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(renv.settings.data_dir))
    out = CliRunner().invoke(build(), ["keys", "create", "--name", "robot-7", "--scope",
                                       "write", "--json"])
    assert out.exit_code == 0, out.output
    token = json.loads(out.stdout)["token"]
    auth = {"Authorization": f"Bearer {token}"}
    assert renv.client.get("/adaptations", headers=auth).status_code == 200
    assert renv.client.post("/contexts/999/retire", headers=auth).status_code == 404
    bad = {"Authorization": f"Bearer {token}x"}
    assert renv.client.post("/contexts/999/retire", headers=bad).status_code == 401
    revoke = CliRunner().invoke(build(), ["keys", "revoke", parse_token(token).key_id])
    assert revoke.exit_code == 0, revoke.output
    secret = parse_token(token).secret
    assert len(secret) >= 40
    assert caplog.records  # something was logged (the capture works)
    assert secret not in caplog.text
    assert secret not in revoke.output
