"""Migrations build the ORM's schema from empty and round-trip, on SQLite and PostgreSQL."""

from __future__ import annotations

import pytest
from sqlalchemy import Engine, inspect

from registry import migrate
from registry.schema import metadata

from .conftest import BACKENDS

pytestmark = pytest.mark.parametrize("empty_engine", BACKENDS, indirect=True)


def _tables(engine: Engine) -> set[str]:
    return set(inspect(engine).get_table_names()) - {"alembic_version"}


def test_upgrade_from_empty_gives_the_orm_schema(empty_engine: Engine) -> None:
    assert migrate.current_revision(empty_engine) is None
    migrate.upgrade(empty_engine)
    assert migrate.current_revision(empty_engine) == migrate.head_revision(empty_engine)
    assert migrate.is_up_to_date(empty_engine)
    assert _tables(empty_engine) == set(metadata.tables)
    assert migrate.schema_diff(empty_engine) == []


def test_downgrade_base_and_upgrade_again_round_trips(empty_engine: Engine) -> None:
    migrate.upgrade(empty_engine)
    migrate.downgrade(empty_engine, "base")
    assert migrate.current_revision(empty_engine) is None
    assert _tables(empty_engine) == set()
    migrate.upgrade(empty_engine, "head")
    assert migrate.schema_diff(empty_engine) == []


def test_constraints_follow_the_naming_convention(empty_engine: Engine) -> None:
    migrate.upgrade(empty_engine)
    insp = inspect(empty_engine)
    uniques = {u["name"] for u in insp.get_unique_constraints("contexts")}
    assert "uq_contexts_model_version_id_context_key" in uniques
    fks = {f["name"] for f in insp.get_foreign_keys("model_aliases")}
    assert "fk_model_aliases_model_id_version_model_versions" in fks
    pointer = {f["name"]: f for f in insp.get_foreign_keys("contexts")}[
        "fk_contexts_id_current_revision_context_revisions"]
    assert pointer["options"] == {"deferrable": True, "initially": "DEFERRED"}


def test_a_schema_drift_is_detected(empty_engine: Engine) -> None:
    migrate.upgrade(empty_engine)
    with empty_engine.begin() as conn:
        conn.exec_driver_sql("DROP INDEX ix_support_trials_context_key")
    diff = migrate.schema_diff(empty_engine)
    assert any(d[0] == "add_index" for d in diff)


def test_each_revision_steps_down_and_up(empty_engine: Engine) -> None:
    migrate.upgrade(empty_engine)
    head = migrate.current_revision(empty_engine)
    migrate.downgrade(empty_engine, "-1")
    assert migrate.current_revision(empty_engine) not in (None, head)
    migrate.upgrade(empty_engine, "+1")
    assert migrate.current_revision(empty_engine) == head
    assert migrate.schema_diff(empty_engine) == []
