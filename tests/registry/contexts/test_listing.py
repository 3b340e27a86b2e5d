"""Listing contexts: ordered by version then label values, filtered by labels; active keys."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from registry.artifacts import LocalArtifactStore
from registry.contexts.service import active_context_keys, list_contexts, retire_context
from registry.db import Database
from registry.errors import ConflictError, NotFoundError
from registry.models.entities import ModelVersion
from registry.models.orm import RegisteredModelRow

from ..factories import add_context, make_context, make_version


def _keys(db: Database, **filters: object) -> list[tuple[int, str]]:
    with db.read() as s:
        return [(c.model_version_id, c.context_key)
                for c in list_contexts(session=s, **filters)]  # type: ignore[arg-type]


def test_contexts_are_listed_by_version_then_label_values_in_schema_order(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    # Made out of order: the list sorts by version, then surface, then tool.
    for surface, tool in [("wood", "hard"), ("steel", "soft"), ("wood", "alpha"),
                          ("steel", "hard")]:
        make_context(db, version, surface, tool)
    other = make_version(db, store, scale=2.0)
    make_context(db, other, "alu", "alpha")
    assert _keys(db) == [
        (version.id, "surface=steel,tool=hard"), (version.id, "surface=steel,tool=soft"),
        (version.id, "surface=wood,tool=alpha"), (version.id, "surface=wood,tool=hard"),
        (other.id, "surface=alu,tool=alpha")]
    assert _keys(db, model_version_id=other.id) == [(other.id, "surface=alu,tool=alpha")]


def test_label_order_is_the_schemas_not_the_alphabets(db: Database, rig: ModelVersion) -> None:
    # instrument comes before condition in the rig's schema.
    add_context(db, rig, {"instrument": "b", "condition": "a"})
    add_context(db, rig, {"instrument": "a", "condition": "z"})
    assert [k for _, k in _keys(db)] == ["instrument=a,condition=z",
                                         "instrument=b,condition=a"]


def test_lists_keep_the_contexts_with_every_given_label(db: Database,
                                                        version: ModelVersion) -> None:
    for surface, tool in [("steel", "soft"), ("steel", "hard"), ("wood", "soft")]:
        make_context(db, version, surface, tool)
    assert [k for _, k in _keys(db, surface="steel")] == ["surface=steel,tool=hard",
                                                          "surface=steel,tool=soft"]
    assert [k for _, k in _keys(db, tool="soft")] == ["surface=steel,tool=soft",
                                                      "surface=wood,tool=soft"]
    assert [k for _, k in _keys(db, labels={"surface": "wood", "tool": "soft"})] == [
        "surface=wood,tool=soft"]
    assert _keys(db, labels={"surface": "glass"}) == []


def test_retired_contexts_are_listed_only_when_asked(db: Database,
                                                     version: ModelVersion) -> None:
    gone = make_context(db, version, "steel", "soft")
    make_context(db, version, "wood", "soft")
    with db.write() as s:
        retire_context(session=s, context_id=gone.id, retired_by="ann")
    assert [k for _, k in _keys(db)] == ["surface=wood,tool=soft"]
    assert [k for _, k in _keys(db, include_retired=True)] == ["surface=steel,tool=soft",
                                                               "surface=wood,tool=soft"]
    with db.read() as s:
        (listed,) = list_contexts(session=s, include_retired=True, surface="steel")
    assert (listed.status, listed.retired_by) == ("retired", "ann")
    assert listed.retired_at is not None


def test_active_keys_of_one_version_are_sorted_and_skip_retired(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    for surface, tool in [("wood", "hard"), ("steel", "soft"), ("glass", "soft")]:
        make_context(db, version, surface, tool)
    gone = make_context(db, version, "alu", "soft")
    with db.write() as s:
        retire_context(session=s, context_id=gone.id, retired_by="ann")
    other = make_version(db, store, scale=2.0)  # version 2 of the same model
    make_context(db, other, "brick", "soft")
    elsewhere = make_version(db, store, name="another", scale=3.0)  # another model's 1
    make_context(db, elsewhere, "clay", "soft")
    with db.read() as s:
        model_id = s.scalars(select(RegisteredModelRow.id)
                             .where(RegisteredModelRow.name == version.name)).one()
        keys = active_context_keys(session=s, model_id=model_id, version=1)
        assert active_context_keys(session=s, model_id=model_id, version=2) == [
            "surface=brick,tool=soft"]
        assert active_context_keys(session=s, model_id=model_id, version=3) == []
    assert keys == ["surface=glass,tool=soft", "surface=steel,tool=soft",
                    "surface=wood,tool=hard"]


def test_retiring_records_who_and_refuses_twice_or_unknown(db: Database,
                                                           version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s:
        retired = retire_context(session=s, context_id=ctx.id, retired_by="ann")
    assert (retired.id, retired.status, retired.retired_by) == (ctx.id, "retired", "ann")
    assert retired.retired_at is not None
    assert retired.retired_at >= ctx.created_at
    assert retired.current == ctx.current
    with db.write() as s, pytest.raises(ConflictError) as err:
        retire_context(session=s, context_id=ctx.id, retired_by="bob")
    assert err.value.details == {"context_id": ctx.id}
    assert f"context {ctx.id} is already retired" in str(err.value)
    with db.write() as s, pytest.raises(NotFoundError) as missing:
        retire_context(session=s, context_id=999, retired_by="bob")
    assert missing.value.details == {"context_id": 999}
    assert "no context with id 999" in str(missing.value)
