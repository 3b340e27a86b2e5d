"""Faults: kill -9 during a job and during streaming, a tampered artifact, a lost database."""

from __future__ import annotations

import json
import os
import sqlite3
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import create_engine
from sqlalchemy.pool import NullPool
from websockets.sync.client import connect

from client.wire import decode_estimates, encode_binary
from registry.db import Database
from tests.app.builders import SURFACE, TOOL, trial, trial_bytes
from tests.app.conftest import PG_ENV, Env, _keys, wait_for_job
from tests.app.stream_helpers import build, raw_samples, serving
from tests.reliability.proxy import TcpProxy
from tests.reliability.service import ServerProcess, server_env
from tests.reliability.state import rows

FINAL = {"succeeded", "failed", "cancelled"}


def integrity(path: Path) -> str:
    """Return SQLite's own verdict on the database file."""
    with sqlite3.connect(path) as conn:
        return str(conn.execute("PRAGMA integrity_check").fetchone()[0])


@pytest.fixture
def proc(renv: Env, tmp_path: Path) -> Iterator[ServerProcess]:
    """A second server, in its own process, on the same bank (SQLite file) as ``renv``."""
    # Gate off: these tests are about crashes, and every job must end with a revision
    # (the gate's own decisions are tested in tests/app/test_gate.py).
    server = ServerProcess(env=server_env(renv.settings, TIPFORCE_ADAPT_GATE="false"),
                           log=tmp_path / "server.log")
    yield server
    server.kill()


def _submit(client: httpx.Client, headers: dict[str, str], seed: int) -> str:
    files = [("trials", (f"k{seed}_{i}.parquet", trial_bytes(trial(seed + i)), "x"))
             for i in range(4)]
    r = client.post("/adaptations", headers=headers, files=files, data={
        "surface": SURFACE, "tool": TOOL, "model": "tiny@1", "mode": "z+readout"})
    assert r.status_code == 202, r.text
    return str(r.json()["id"])


def test_kill_9_during_an_adaptation_job(renv: Env, proc: ServerProcess) -> None:
    renv.app.state.services.jobs.stop()  # only the child process runs jobs
    db_file = Path(renv.db.engine.url.database or "")
    proc.start()
    with httpx.Client(base_url=proc.url, timeout=30) as c:
        jobs = [_submit(c, renv.writer, 100 + 10 * i) for i in range(3)]
        deadline = time.monotonic() + 60
        running: list[str] = []
        while not running and time.monotonic() < deadline:  # any of the three will do
            running = [j for j in jobs if c.get(f"/adaptations/{j}").json()["state"]
                       == "running"]
    proc.kill()  # SIGKILL: no shutdown handler, the fit is cut wherever it was
    assert running, "no job was seen running"
    killed = jobs.index(running[0])
    assert integrity(db_file) == "ok"
    before = rows(renv.db)
    assert any(r for r in before["adaptation_jobs"])
    proc.start()  # the restart recovers the interrupted job
    with httpx.Client(base_url=proc.url, timeout=30) as c:
        done = [wait_for_job(c, j) for j in jobs]
    proc.stop()
    assert [d["state"] for d in done] == ["succeeded"] * 3, done
    assert done[killed]["attempts"] == 2  # the killed attempt, then the retry
    after = rows(renv.db)
    revisions = after["context_revisions"]
    # One revision per succeeded job and nothing else: no half-written context.
    with renv.db.read() as session:
        from registry.contexts.service import context_history
        history = context_history(session=session,
                                  context_id=int(str(done[0]["context_id"])))
    assert len(history) == len(revisions) == 3
    assert sorted(h.revision for h in history) == [1, 2, 3]
    assert {d["revision"] for d in done} == {1, 2, 3}
    assert integrity(db_file) == "ok"


def test_kill_9_during_streaming(database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    senv = build(database, tmp_path, backbone_dir)
    db_file = Path(database.engine.url.database or "")
    before = rows(database)
    server = ServerProcess(env=server_env(senv.settings), log=tmp_path / "server.log")
    x = raw_samples(senv.runtime, 40)
    try:
        for attempt in range(2):  # stream, kill -9 mid-stream, restart, stream again
            server.start()
            with connect(server.url.replace("http", "ws") + "/v2/models/tiny/stream") as ws:
                ws.send(json.dumps({"type": "open", "surface": "steel", "tool": "hard"}))
                assert json.loads(ws.recv(timeout=30))["type"] == "opened"
                for seq in range(1, 4):
                    ws.send(encode_binary(seq, x[10 * seq - 10: 10 * seq]))
                    raw = ws.recv(timeout=30)
                    assert isinstance(raw, bytes)
                    assert len(decode_estimates(raw).adc) == 10
                if attempt == 0:
                    ws.send(encode_binary(4, x[30:40]))  # in flight when the server dies
                    server.kill()
                else:
                    server.stop()
    finally:
        server.kill()
    assert integrity(db_file) == "ok"
    assert rows(database) == before  # streaming stores nothing


def test_a_tampered_artifact_is_refused_at_load(renv: Env, tmp_path: Path) -> None:
    from app.serving.models import ModelCache
    from registry.artifacts import LocalArtifactStore
    from registry.errors import ArtifactIntegrityError
    from registry.models.service import get_model_version

    store_dir = renv.settings.registry.artifacts_dir
    onnx = max((p for p in store_dir.rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    original = onnx.read_bytes()
    data = bytearray(original)
    data[len(data) // 2] ^= 0x01  # one byte
    onnx.write_bytes(bytes(data))
    x = trial(3).features()[None, :64]
    r = renv.client.post("/v2/models/tiny/infer", json={"inputs": [{
        "name": "window", "shape": list(x.shape), "datatype": "FP32",
        "data": x.ravel().tolist()}]})
    assert r.status_code == 500, r.text
    assert "corrupt" in r.json()["error"]
    assert "refusing to load" in r.json()["error"]
    # The unpacked cache is checked too: tamper a cached graph of a good store.
    onnx.write_bytes(original)
    with renv.db.read() as session:
        version = get_model_version(session=session, name="tiny", ref="1")
    cache = ModelCache(LocalArtifactStore(store_dir), tmp_path / "cache2")
    cache.get(version)
    cached = max((p for p in (tmp_path / "cache2").rglob("*.onnx")),
                 key=lambda p: p.stat().st_size)
    blob = bytearray(cached.read_bytes())
    blob[100] ^= 0x01
    cached.write_bytes(bytes(blob))
    with pytest.raises(ArtifactIntegrityError):
        ModelCache(LocalArtifactStore(store_dir), tmp_path / "cache2").get(version)


@pytest.fixture
def pg_behind_proxy(tmp_path: Path, backbone_dir: Path) -> Iterator[tuple[Database, TcpProxy]]:
    """A fresh PostgreSQL schema reached through a proxy the test can cut."""
    from sqlalchemy import make_url

    from registry import migrate
    from registry.db import make_engine

    url = os.environ.get(PG_ENV)
    if not url:
        pytest.skip(f"{PG_ENV} is not set")
    target = make_url(url)
    proxy = TcpProxy(target.host or "127.0.0.1", target.port or 5432).start()
    schema = f"rel_{uuid.uuid4().hex[:12]}"
    admin = create_engine(url, poolclass=NullPool)
    with admin.begin() as conn:
        conn.exec_driver_sql(f'CREATE SCHEMA "{schema}"')
    via = target.set(host="127.0.0.1", port=proxy.port).render_as_string(hide_password=False)
    engine = make_engine(via, connect_args={"options": f"-csearch_path={schema}",
                                            "connect_timeout": 2})
    migrate.upgrade(engine)
    db = Database(engine)
    try:
        yield db, proxy
    finally:
        db.dispose()
        proxy.stop()
        with admin.begin() as conn:
            conn.exec_driver_sql(f'DROP SCHEMA "{schema}" CASCADE')
        admin.dispose()


@pytest.mark.postgres
def test_a_lost_database_gives_503_while_cached_models_stream_and_recovers(
        pg_behind_proxy: tuple[Database, TcpProxy], tmp_path: Path, backbone_dir: Path) -> None:
    db, proxy = pg_behind_proxy
    senv = build(db, tmp_path, backbone_dir, cache_ttl_s=600.0)
    writer = _keys(db)["write"]
    x = raw_samples(senv.runtime, 60)
    with serving(senv.app) as url, httpx.Client(base_url=url, timeout=30) as c, \
            connect(url.replace("http", "ws") + "/v2/models/tiny/stream") as ws:
        ws.send(json.dumps({"type": "open", "surface": "steel", "tool": "hard"}))
        assert json.loads(ws.recv(timeout=30))["type"] == "opened"
        assert c.get("/models").status_code == 200
        proxy.cut()
        for path in ("/models", "/contexts", "/adaptations", "/v2/health/ready"):
            r = c.get(path)
            assert r.status_code == 503, (path, r.text)
        r = c.post("/adaptations", headers=writer, data={
            "surface": SURFACE, "tool": TOOL, "model": "tiny@1"},
            files=[("trials", ("a.parquet", trial_bytes(trial(5)), "x"))])
        assert r.status_code == 503, r.text
        assert r.json()["error"]["code"] == "unavailable"
        for seq in range(1, 6):  # the open stream keeps its model and context
            ws.send(encode_binary(seq, x[10 * seq - 10: 10 * seq]))
            raw = ws.recv(timeout=30)
            assert isinstance(raw, bytes), raw
            assert decode_estimates(raw).seq == seq
        assert c.get("/v2/health/live").status_code == 200
        proxy.restore()
        deadline = time.monotonic() + 20
        status = 0
        while status != 200 and time.monotonic() < deadline:
            status = c.get("/models").status_code
            time.sleep(0.1)
        assert status == 200  # recovered without a restart
        assert c.get("/v2/health/ready").status_code == 200
        r = c.post("/adaptations", headers=writer, data={
            "surface": SURFACE, "tool": TOOL, "model": "tiny@1"},
            files=[("trials", ("a.parquet", trial_bytes(trial(5)), "x"))])
        assert r.status_code == 202, r.text
