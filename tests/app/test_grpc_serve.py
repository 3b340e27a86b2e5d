"""The OIP gRPC server's wiring: `tipforce serve --grpc-port`, and the limits it shares
with REST (rate, message size)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
import tritonclient.grpc as grpcclient
from tritonclient.utils import InferenceServerException

from app.background import free_port, running
from app.main import create_app
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from tests.app.conftest import make_settings, register_tiny


def test_tipforce_serve_opens_the_grpc_port(tmp_path: Path) -> None:
    port, grpc_port = free_port(), free_port()
    env = {**os.environ, "TIPFORCE_DATA_DIR": str(tmp_path)}
    env.pop("TIPFORCE_DATABASE_URL", None)
    proc = subprocess.Popen([sys.executable, "-c", "from app.cli import main; main()", "serve",
                             "--port", str(port), "--grpc-port", str(grpc_port),
                             "--log-level", "warning"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/v2/health/ready").status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert proc.poll() is None, proc.communicate()[0]
            assert time.monotonic() < deadline, "the server did not start in 60 s"
            time.sleep(0.2)
        with grpcclient.InferenceServerClient(f"127.0.0.1:{grpc_port}") as c:
            assert c.is_server_live()
            assert c.is_server_ready()
            with pytest.raises(InferenceServerException) as err:
                c.get_model_metadata("nothing-registered")
            assert err.value.status() == "StatusCode.NOT_FOUND"
    finally:
        proc.terminate()
        out = proc.communicate(timeout=30)[0]
    assert f"OIP gRPC on 127.0.0.1:{grpc_port}" in out


def test_grpc_shares_the_rate_and_size_limits(database: Database, tmp_path: Path,
                                              backbone_dir: Path) -> None:
    grpc_port = free_port()
    settings = make_settings(tmp_path, database, grpc_port=grpc_port, rate_limit_per_s=0.01,
                             rate_limit_burst=2, max_request_bytes=32 * 1024)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    with running(create_app(settings, db=database)), \
            grpcclient.InferenceServerClient(f"127.0.0.1:{grpc_port}") as c:
        x = np.zeros((4, 100, 24), np.float32)  # 38 KiB: over the message limit
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        with pytest.raises(InferenceServerException) as err:
            c.infer("tiny", [inp])
        assert err.value.status() == "StatusCode.RESOURCE_EXHAUSTED"
        # The refused message never reached the servicer: the burst of two is still whole.
        assert c.is_server_live()
        assert c.is_server_live()
        with pytest.raises(InferenceServerException) as err:
            c.is_server_live()
        assert err.value.status() == "StatusCode.RESOURCE_EXHAUSTED"
        assert "TIPFORCE_RATE_LIMIT_PER_S" in (err.value.message() or "")


def test_serve_flags_are_settings_not_environment(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import uvicorn

    import app.main
    from app import commands
    from app.settings import Settings

    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("TIPFORCE_GRPC_PORT", raising=False)
    monkeypatch.delenv("TIPFORCE_GRPC_HOST", raising=False)
    built: list[Settings] = []
    monkeypatch.setattr(app.main, "create_app", lambda settings: built.append(settings))
    monkeypatch.setattr(uvicorn, "run", lambda *args, **kwargs: None)
    commands.serve(host="127.0.0.2", port=1, migrate=False, log_level="info", grpc_port=9,
                   workers=1)
    assert [(s.grpc_host, s.grpc_port) for s in built] == [("127.0.0.2", 9)]
    assert "TIPFORCE_GRPC_PORT" not in os.environ
    assert "TIPFORCE_GRPC_HOST" not in os.environ


def test_worker_processes_get_the_parents_settings(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    from app import commands
    from app.settings import Settings

    settings = Settings(data_dir=tmp_path, grpc_port=9, grpc_host="127.0.0.2")
    with commands._multiprocess_environment(settings):
        passed = Settings.model_validate_json(os.environ[commands.SETTINGS_ENV])
        shared = os.environ["TIPFORCE_STREAM_SHARED_DIR"]
    # The same settings, with the start's shared live-board directory for the streams.
    assert passed.stream.shared_dir == Path(shared)
    assert passed.model_copy(update={"stream": settings.stream}) == settings
    assert commands.SETTINGS_ENV not in os.environ
