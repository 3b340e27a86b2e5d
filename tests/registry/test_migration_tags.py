"""The tags-and-deletion revision upgrades and downgrades with data, on both backends."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import Engine, inspect, text

from registry import migrate
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.errors import ConflictError
from registry.services import Registry

from .conftest import BACKENDS
from .factories import make_context, make_version

pytestmark = pytest.mark.parametrize("empty_engine", BACKENDS, indirect=True)

BEFORE = "e5c1a7d3b942"  # context labels, the revision before tags and deletion
NEW_TABLES = {"model_version_tags", "context_tags", "model_version_deletions"}


def _count(db: Database, sql: str) -> int:
    with db.read() as s:
        return int(s.execute(text(sql)).scalar() or 0)


def test_round_trip_with_a_deleted_version_and_tags(empty_engine: Engine,
                                                    tmp_path: Path) -> None:
    migrate.upgrade(empty_engine, BEFORE)
    migrate.upgrade(empty_engine)
    assert set(inspect(empty_engine).get_table_names()) >= NEW_TABLES
    db = Database(empty_engine)
    store = LocalArtifactStore(tmp_path / "artifacts")
    reg = Registry(db, store)
    v1 = make_version(db, store, "m")
    v2 = make_version(db, store, "m")
    reg.set_alias(name="m", alias="production", version=1, moved_by="t")
    reg.set_alias(name="m", alias="staging", version=2, moved_by="t")
    make_context(db, v1)
    make_context(db, v2)
    reg.set_version_tag(name="m", version=1, key="k", value="v", set_by="t")
    reg.delete_alias(name="m", alias="staging", moved_by="t")
    reg.delete_version(name="m", version=2, deleted_by="t")
    assert _count(db, "SELECT count(*) FROM alias_events") == 3

    migrate.downgrade(empty_engine, BEFORE)
    assert not NEW_TABLES & set(inspect(empty_engine).get_table_names())
    # The move to the deleted version went (the old foreign key would refuse it); the rest
    # of the history stayed, and it is append-only again.
    assert _count(db, "SELECT count(*) FROM alias_events") == 2
    fks = {f["name"] for f in inspect(empty_engine).get_foreign_keys("alias_events")}
    assert "fk_alias_events_model_id_to_version_model_versions" in fks
    for sql in ("DELETE FROM context_revisions", "UPDATE alias_events SET note = 'x'",
                "DELETE FROM alias_events"):
        with pytest.raises(ConflictError), db.write() as s:
            s.execute(text(sql))

    migrate.upgrade(empty_engine)
    assert migrate.schema_diff(empty_engine) == []
    for sql in ("DELETE FROM context_revisions", "UPDATE context_revisions SET note = 'x'",
                "DELETE FROM alias_events"):
        with pytest.raises(ConflictError), db.write() as s:
            s.execute(text(sql))
    reg.set_alias(name="m", alias="production", version=1, moved_by="t")
    assert reg.get_model_version("m").version == 1
    db.dispose()
