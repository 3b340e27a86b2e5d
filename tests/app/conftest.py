"""A real app per test: a copied migrated SQLite file (or a fresh PostgreSQL schema), a
temporary data directory, and a tiny exported backbone registered as ``tiny``."""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from fastapi import FastAPI
from sqlalchemy import create_engine
from sqlalchemy.pool import NullPool

from app.background import running
from app.main import create_app
from app.settings import Settings
from registry import migrate
from registry.artifacts import LocalArtifactStore
from registry.config import sqlite_url
from registry.db import Database, make_engine
from registry.keys.service import create_api_key
from registry.services import Bundle, Registry
from tests.app.builders import export_tiny_backbone

PG_ENV = "TIPFORCE_TEST_POSTGRES_URL"
BACKENDS = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]


@pytest.fixture(scope="session")
def backbone_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return a directory with a tiny exported artifact set (exported once per session)."""
    return export_tiny_backbone(tmp_path_factory.mktemp("backbone"))


@pytest.fixture(scope="session")
def rig_backbone_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return a backbone of another signal schema (tests/app/rig.py), exported once."""
    from tests.app.rig import export_rig_backbone

    return export_rig_backbone(tmp_path_factory.mktemp("rig-backbone"))


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return a SQLite file migrated to head once."""
    path = tmp_path_factory.mktemp("template") / "tipforce.db"
    engine = make_engine(sqlite_url(path))
    migrate.upgrade(engine)
    engine.dispose()
    return path


@dataclass
class Env:
    """One test's service: the app, a client, keys and the database."""

    app: FastAPI
    client: httpx.Client
    url: str
    db: Database
    settings: Settings
    admin: dict[str, str]
    writer: dict[str, str]
    reader: dict[str, str]


def _database(request: pytest.FixtureRequest, tmp_path: Path,
              template: Path) -> Iterator[Database]:
    backend = getattr(request, "param", "sqlite")
    if backend == "sqlite":
        path = tmp_path / "tipforce.db"
        shutil.copy(template, path)
        db = Database.from_url(sqlite_url(path))
        yield db
        db.dispose()
        return
    url = os.environ.get(PG_ENV)
    if not url:
        pytest.skip(f"{PG_ENV} is not set")
    schema = f"app_{uuid.uuid4().hex[:12]}"
    admin = create_engine(url, poolclass=NullPool)
    with admin.begin() as conn:
        conn.exec_driver_sql(f'CREATE SCHEMA "{schema}"')
    engine = make_engine(url, connect_args={"options": f"-csearch_path={schema}"})
    migrate.upgrade(engine)
    db = Database(engine)
    try:
        yield db
    finally:
        db.dispose()
        with admin.begin() as conn:
            conn.exec_driver_sql(f'DROP SCHEMA "{schema}" CASCADE')
        admin.dispose()


@pytest.fixture
def database(request: pytest.FixtureRequest, tmp_path: Path,
             sqlite_template: Path) -> Iterator[Database]:
    """Yield a migrated database of the requested backend (default SQLite)."""
    yield from _database(request, tmp_path, sqlite_template)


def register_tiny(db: Database, store: LocalArtifactStore, backbone: Path,
                  name: str = "tiny", alias: str | None = "production") -> None:
    """Register the tiny backbone as the next version of ``name`` with ``alias``."""
    Registry(db, store).register_version(name=name, bundle=Bundle.from_dir(backbone),
                                         alias=alias, alias_note="", created_by="tests")


def make_settings(tmp_path: Path, db: Database, **overrides: object) -> Settings:
    """Return settings on the test's data directory and database."""
    url = db.engine.url.render_as_string(hide_password=False)
    values: dict[str, object] = {"job_poll_s": 0.05, "cache_ttl_s": 0.0, **overrides}
    return Settings(data_dir=tmp_path / "data", database_url=url, **values)  # type: ignore[arg-type]


def _keys(db: Database) -> dict[str, dict[str, str]]:
    out = {}
    with db.write() as session:
        for scope in ("admin", "write", "read"):
            _, token = create_api_key(session=session, name=f"test-{scope}", scopes=[scope],
                                      created_by="tests")
            out[scope] = {"Authorization": f"Bearer {token}"}
    return out


@pytest.fixture
def env(database: Database, tmp_path: Path, backbone_dir: Path) -> Iterator[Env]:
    """Yield a started app (jobs in-process) with the tiny model registered."""
    settings = make_settings(tmp_path, database)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    keys = _keys(database)
    app = create_app(settings, db=database)
    with running(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        yield Env(app=app, client=client, url=url, db=database, settings=settings,
                  admin=keys["admin"], writer=keys["write"], reader=keys["read"])


@pytest.fixture
def rig_env(env: Env, rig_backbone_dir: Path) -> Env:
    """The ``env`` service with the rig backbone registered too, as ``rig@1`` (production)."""
    from tests.app.rig import upload_version

    upload_version(env.client, env.admin, rig_backbone_dir)
    return env


def wait_for_job(client: httpx.Client, job_id: str,
                 timeout_s: float = 60.0) -> dict[str, object]:
    """Poll a job until it is final; return its body."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body: dict[str, object] = client.get(f"/adaptations/{job_id}").json()
        if body["state"] in ("succeeded", "rejected", "failed", "cancelled"):
            return body
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish in {timeout_s} s")
