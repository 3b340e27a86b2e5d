"""Engines and sessions: SQLite (WAL, foreign keys, busy timeout) or PostgreSQL by URL.

Use :meth:`Database.write` for a unit of work that changes rows and :meth:`Database.read`
for one that only reads. On SQLite a write transaction starts with ``BEGIN IMMEDIATE``:
it takes the write lock up front, so two writers queue on the busy timeout instead of
failing when a read lock cannot be upgraded. On PostgreSQL services lock the rows they
change (``SELECT ... FOR UPDATE`` / ``UPDATE ... RETURNING``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sqlalchemy.exc
from sqlalchemy import Engine, create_engine, event, make_url
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session, sessionmaker

from registry.config import default_database_url, normalise_url
from registry.errors import ConflictError

SQLITE_BUSY_TIMEOUT_MS = 30_000
_WRITE_OPTION = "tipforce_write"


def _install_sqlite_hooks(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy, not the sqlite3 module, decide when transactions begin.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA foreign_keys = ON")
        cursor.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA journal_mode = WAL")
        cursor.execute("PRAGMA synchronous = NORMAL")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Connection) -> None:
        immediate = conn.get_execution_options().get(_WRITE_OPTION, False)
        conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")


def make_engine(url: str | None = None, **kwargs: Any) -> Engine:
    """Create an engine for the URL (default: ``$TIPFORCE_DATABASE_URL`` or the SQLite file)."""
    url = normalise_url(url or default_database_url())
    if url.startswith("sqlite"):
        path = make_url(url).database
        if path and path != ":memory:" and not path.startswith("file:"):
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        kwargs.setdefault("connect_args", {}).setdefault("check_same_thread", False)
        engine = create_engine(url, **kwargs)
        _install_sqlite_hooks(engine)
        return engine
    kwargs.setdefault("pool_pre_ping", True)
    return create_engine(url, **kwargs)


@dataclass
class Database:
    """An engine with its read and write session factories."""

    engine: Engine

    def __post_init__(self) -> None:
        self._read = sessionmaker(self.engine, expire_on_commit=False)
        writer = self.engine.execution_options(**{_WRITE_OPTION: True})
        self._write = sessionmaker(writer, expire_on_commit=False)

    @classmethod
    def from_url(cls, url: str | None = None, **kwargs: Any) -> Database:
        """Open the database at the URL (default: from the environment)."""
        return cls(make_engine(url, **kwargs))

    @property
    def is_sqlite(self) -> bool:
        """Return whether the backend is SQLite."""
        return self.engine.dialect.name == "sqlite"

    @contextmanager
    def write(self) -> Iterator[Session]:
        """Yield a session whose work is committed at the end, rolled back on error.

        A constraint the database enforces (unique key, foreign key, check, append-only
        trigger) surfaces as ConflictError, so callers handle one error hierarchy.
        """
        try:
            with self._write() as session, session.begin():
                yield session
        except sqlalchemy.exc.IntegrityError as exc:
            reason = str(exc.orig).strip().splitlines()[0] if exc.orig else str(exc)
            raise ConflictError(f"the database refused the change: {reason}",
                                reason=reason) from exc

    @contextmanager
    def read(self) -> Iterator[Session]:
        """Yield a session for reads; anything it changes is rolled back."""
        with self._read() as session:
            try:
                yield session
            finally:
                session.rollback()

    def dispose(self) -> None:
        """Close every pooled connection."""
        self.engine.dispose()


def insert_ignore(session: Session, table: Any, values: dict[str, Any],
                  conflict: tuple[str, ...]) -> None:
    """Insert a row unless one with the same unique key exists (race-free on both backends)."""
    if session.get_bind().dialect.name == "postgresql":
        from sqlalchemy.dialects.postgresql import insert as pg_insert

        session.execute(pg_insert(table).values(**values).on_conflict_do_nothing(
            index_elements=list(conflict)))
    else:
        from sqlalchemy.dialects.sqlite import insert as sqlite_insert

        session.execute(sqlite_insert(table).values(**values).on_conflict_do_nothing(
            index_elements=list(conflict)))
