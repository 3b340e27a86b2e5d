"""A served app outside pytest fixtures (bench scripts) and a server in its own process.

Reuses the builders of tests/app (tiny exported backbone, migrated SQLite, keys) so the
reliability tests and benches exercise the same service the API tests do.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

from app.background import free_port, running
from app.main import create_app
from app.settings import Settings
from registry import migrate
from registry.artifacts import LocalArtifactStore
from registry.config import sqlite_url
from registry.db import Database, make_engine
from tests.app.builders import export_tiny_backbone
from tests.app.conftest import Env, _keys, make_settings, register_tiny

ROOT = Path(__file__).resolve().parents[2]


def prepare_bank(root: Path, backbone: Path | None = None) -> tuple[Database, Settings,
                                                                    dict[str, dict[str, str]]]:
    """Migrate a SQLite file under ``root``, register the tiny model, create three keys."""
    root.mkdir(parents=True, exist_ok=True)
    backbone = backbone or export_tiny_backbone(root / "backbone")
    path = root / "tipforce.db"
    engine = make_engine(sqlite_url(path))
    migrate.upgrade(engine)
    engine.dispose()
    db = Database.from_url(sqlite_url(path))
    settings = make_settings(root, db)
    register_tiny(db, LocalArtifactStore(settings.registry.artifacts_dir), backbone)
    return db, settings, _keys(db)


@contextmanager
def served(root: Path, backbone: Path | None = None, **overrides: object) -> Iterator[Env]:
    """Serve a fresh bank in this process (a uvicorn thread); yield the test Env."""
    db, settings, keys = prepare_bank(root, backbone)
    if overrides:
        settings = make_settings(root, db, **overrides)
    app = create_app(settings, db=db)
    try:
        with running(app) as url, httpx.Client(base_url=url, timeout=60) as client:
            yield Env(app=app, client=client, url=url, db=db, settings=settings,
                      admin=keys["admin"], writer=keys["write"], reader=keys["read"])
    finally:
        db.dispose()


@dataclass
class ServerProcess:
    """``uvicorn`` serving ``app.main:create_app`` in a child process on a free port."""

    env: dict[str, str]
    log: Path
    port: int = 0
    proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        """Return the base URL."""
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout_s: float = 60.0) -> ServerProcess:
        """Start the server and wait until it answers ``/v2/health/live``."""
        self.port = free_port()
        cmd = [sys.executable, "-m", "uvicorn", "--factory", "app.main:create_app",
               "--host", "127.0.0.1", "--port", str(self.port), "--log-level", "warning",
               "--ws", "websockets-sansio"]
        with self.log.open("ab") as out:
            self.proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, **self.env},
                                         stdout=out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}: "
                                   f"{self.log.read_text()[-2000:]}")
            try:
                if httpx.get(f"{self.url}/v2/health/live", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.kill()
        raise RuntimeError(f"server did not start in {timeout_s} s")

    def kill(self) -> None:
        """Kill the server with SIGKILL (no shutdown handlers run) and reap it."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        """Stop the server gracefully (SIGTERM), or kill it if it hangs."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.kill()


def server_env(settings: Settings, **extra: str) -> dict[str, str]:
    """Return the environment that gives a child server the same settings."""
    env = {"TIPFORCE_DATA_DIR": str(settings.data_dir),
           "TIPFORCE_DATABASE_URL": settings.database_url,
           "TIPFORCE_JOB_POLL_S": str(settings.job_poll_s),
           "TIPFORCE_CACHE_TTL_S": str(settings.cache_ttl_s)}
    env.update(extra)
    return env
