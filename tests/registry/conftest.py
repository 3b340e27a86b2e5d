"""Per-test databases: a copy of a once-migrated SQLite file, or a fresh PostgreSQL schema."""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine, create_engine
from sqlalchemy.pool import NullPool

from registry import migrate
from registry.artifacts import LocalArtifactStore
from registry.config import sqlite_url
from registry.db import Database, make_engine

PG_ENV = "TIPFORCE_TEST_POSTGRES_URL"
BACKENDS = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return a SQLite file migrated to head once for the whole session."""
    path = tmp_path_factory.mktemp("template") / "registry.db"
    engine = make_engine(sqlite_url(path))
    migrate.upgrade(engine)
    engine.dispose()  # checkpoints the WAL into the main file before it is copied
    return path


def pg_url() -> str:
    """Return the PostgreSQL test URL or skip the test."""
    url = os.environ.get(PG_ENV)
    if not url:
        pytest.skip(f"{PG_ENV} is not set")
    return url


class PgSchema:
    """A throwaway PostgreSQL schema and engines whose search_path points at it."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.name = f"t_{uuid.uuid4().hex[:12]}"
        self._admin = create_engine(
            url, poolclass=NullPool, connect_args={"options": "-csynchronous_commit=off"})
        with self._admin.begin() as conn:
            conn.exec_driver_sql(f'CREATE SCHEMA "{self.name}"')

    def engine(self, **kwargs: object) -> Engine:
        """Return an engine whose connections use only this schema."""
        return make_engine(self.url, connect_args={"options": self.options}, **kwargs)  # type: ignore[arg-type]

    @property
    def options(self) -> str:
        """Return libpq options: this schema only; no fsync wait per commit (tests only)."""
        return f"-csearch_path={self.name} -csynchronous_commit=off"

    def drop(self) -> None:
        """Drop the schema with everything in it."""
        with self._admin.begin() as conn:
            conn.exec_driver_sql(f'DROP SCHEMA "{self.name}" CASCADE')
        self._admin.dispose()


@pytest.fixture
def empty_engine(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Engine]:
    """Yield an engine on an empty database of the requested backend."""
    backend = request.param
    if backend == "sqlite":
        engine = make_engine(sqlite_url(tmp_path / "empty.db"))
        yield engine
        engine.dispose()
        return
    schema = PgSchema(pg_url())
    engine = schema.engine()
    try:
        yield engine
    finally:
        engine.dispose()
        schema.drop()


@pytest.fixture(params=BACKENDS)
def db(request: pytest.FixtureRequest, tmp_path: Path, sqlite_template: Path) -> Iterator[Database]:
    """Yield a migrated database of its own on each backend."""
    if request.param == "sqlite":
        path = tmp_path / "registry.db"
        shutil.copyfile(sqlite_template, path)
        database = Database.from_url(sqlite_url(path))
        yield database
        database.dispose()
        return
    schema = PgSchema(pg_url())
    engine = schema.engine()
    try:
        migrate.upgrade(engine)
        database = Database(engine)
        yield database
    finally:
        engine.dispose()
        schema.drop()


@pytest.fixture
def store(tmp_path: Path) -> LocalArtifactStore:
    """Return an empty artifact store."""
    return LocalArtifactStore(tmp_path / "artifacts")
