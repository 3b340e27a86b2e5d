"""One unit of work: a transaction per call, and the commit hooks fired after it commits."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from sqlalchemy.orm import Session

from registry.artifacts import ArtifactStore
from registry.db import Database
from registry.hooks import CommitHooks, Topic


class UnitOfWork:
    """The database, the artifact store and the hooks every ``Registry`` method uses."""

    db: Database
    store: ArtifactStore
    hooks: CommitHooks

    @contextmanager
    def _write(self, *changes: Topic) -> Iterator[Session]:
        with self.db.write() as session:
            yield session
        self.hooks.fire(changes)  # reached only when the commit succeeded

    @contextmanager
    def _read(self) -> Iterator[Session]:
        with self.db.read() as session:
            yield session
