"""The tables' CHECK constraints: the ORM's rendering matches what the migrations created."""

from __future__ import annotations

import pytest
from sqlalchemy import inspect

from registry.contexts.orm import CONTEXT_STATUSES, REVISION_SOURCES, _in
from registry.db import Database


def test_a_membership_check_names_the_column_and_quotes_each_value() -> None:
    assert _in("status", ("active", "retired")) == "status IN ('active', 'retired')"
    assert _in("kind", ("one",)) == "kind IN ('one')"


@pytest.mark.parametrize(("table", "check", "column", "values"), [
    ("contexts", "ck_contexts_status_valid", "status", CONTEXT_STATUSES),
    ("context_revisions", "ck_context_revisions_source_valid", "source", REVISION_SOURCES),
])
def test_the_orm_checks_are_the_migrated_ones(db: Database, table: str, check: str,
                                              column: str, values: tuple[str, ...]) -> None:
    if db.engine.dialect.name != "sqlite":
        pytest.skip("PostgreSQL rewrites the check's text")
    found = {c["name"]: c["sqltext"] for c in inspect(db.engine).get_check_constraints(table)}
    assert found[check] == _in(column, values)
