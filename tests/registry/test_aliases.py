"""Aliases move, roll back and delete; every move is kept; the schema guards the target."""

from __future__ import annotations

import pytest
from sqlalchemy import text

from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.errors import ConflictError, InvalidError, NotFoundError
from registry.models.aliases import (
    alias_history,
    delete_alias,
    rollback_alias,
    set_alias,
    version_at,
)
from registry.models.service import resolve_model

from .factories import make_version


@pytest.fixture
def three(db: Database, store: LocalArtifactStore) -> Database:
    for _ in range(3):
        make_version(db, store, "m")
    return db


def test_every_move_is_recorded_with_who_when_from_to(three: Database) -> None:
    db = three
    with db.write() as s:
        set_alias(session=s, name="m", alias="production", version=1, moved_by="ann")
    with db.write() as s:
        set_alias(session=s, name="m", alias="production", version=3, moved_by="bob",
                  note="better val rmse")
    with db.write() as s:
        back = rollback_alias(session=s, name="m", alias="production", moved_by="ann")
    assert (back.from_version, back.to_version, back.action) == (3, 1, "rollback")
    with db.write() as s:
        delete_alias(session=s, name="m", alias="production", moved_by="cat")
    with db.read() as s:
        events = alias_history(session=s, name="m", alias="production")
        with pytest.raises(NotFoundError):
            resolve_model(session=s, ref="m@production")
    assert [(e.action, e.from_version, e.to_version, e.moved_by) for e in events] == [
        ("set", None, 1, "ann"), ("set", 1, 3, "bob"), ("rollback", 3, 1, "ann"),
        ("delete", 1, None, "cat")]
    assert events[1].note == "better val rmse"
    assert [e.moved_at for e in events] == sorted(e.moved_at for e in events)
    with db.read() as s:
        assert version_at(session=s, name="m", alias="production",
                          when=events[1].moved_at) == 3


def test_rollback_needs_an_earlier_version(three: Database) -> None:
    with three.write() as s:
        set_alias(session=s, name="m", alias="staging", version=2, moved_by="ann")
    with three.write() as s, pytest.raises(ConflictError) as err:
        rollback_alias(session=s, name="m", alias="staging", moved_by="ann")
    assert err.value.code == "conflict"


def test_aliases_must_name_an_existing_version_and_not_look_like_one(three: Database) -> None:
    with three.write() as s:
        with pytest.raises(NotFoundError):
            set_alias(session=s, name="m", alias="production", version=7, moved_by="x")
        for bad in ("3", "latest", "has space"):
            with pytest.raises(InvalidError):
                set_alias(session=s, name="m", alias=bad, version=1, moved_by="x")


def test_the_schema_forbids_an_alias_to_another_models_version(
        three: Database, store: LocalArtifactStore) -> None:
    db = three
    make_version(db, store, "other")  # only version 1 exists for 'other'
    with db.write() as s:
        set_alias(session=s, name="other", alias="production", version=1, moved_by="x")
    with pytest.raises(ConflictError, match="database refused"), db.write() as s:
        s.execute(text("UPDATE model_aliases SET version = 3 WHERE alias = 'production'"))
