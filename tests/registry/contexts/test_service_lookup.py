"""Looking a context up: by (model version, labels) or id, for inference, and its history."""

from __future__ import annotations

import pytest
from sqlalchemy import text

from registry.contexts.service import (
    context_for_inference,
    context_history,
    get_context,
    get_context_by_id,
    retire_context,
)
from registry.db import Database
from registry.errors import ConflictError, ContextModelMismatchError, InvalidError, NotFoundError
from registry.models.entities import ModelVersion

from ..factories import add_context, make_context
from .revisions import full_revision

TOOL4 = {"instrument": "Tool_4", "condition": "Pitch_2"}
TOOL4_KEY = "instrument=Tool_4,condition=Pitch_2"


def test_a_context_is_found_by_its_version_and_labels_in_any_order(
        db: Database, rig: ModelVersion) -> None:
    made = add_context(db, rig, TOOL4)
    add_context(db, rig, {"instrument": "Tool_1", "condition": "Pitch_2"})
    with db.read() as s:
        found = get_context(session=s, model_version_id=rig.id,
                            labels={"condition": "Pitch_2", "instrument": "Tool_4"})
    assert found == made
    assert list(found.labels.items()) == list(TOOL4.items())
    assert found.context_key == TOOL4_KEY
    assert (found.model_name, found.model_version, found.model_version_id) == (
        rig.name, rig.version, rig.id)


def test_a_context_reads_back_every_field_it_was_recorded_with(
        db: Database, version: ModelVersion) -> None:
    made = make_context(db, version, **full_revision().model_dump())
    with db.read() as s:
        found = get_context_by_id(session=s, context_id=made.id)
    assert found == made
    assert (found.status, found.current_revision, found.created_by) == ("active", 1, "tester")
    assert (found.retired_at, found.retired_by, found.tags) == (None, None, {})
    assert found.current.created_at == found.created_at
    assert (found.current.context_id, found.current.is_current) == (made.id, True)
    assert found.current.model_dump(exclude={"id", "context_id", "created_at"}) == {
        **full_revision().model_dump(), "revision": 1, "is_current": True,
        "created_by": "tester"}


def test_a_missing_context_is_not_found_naming_the_version_and_key(
        db: Database, rig: ModelVersion) -> None:
    add_context(db, rig, {"instrument": "Tool_1", "condition": "Pitch_2"})
    with db.read() as s, pytest.raises(NotFoundError) as err:
        get_context(session=s, model_version_id=rig.id, labels=TOOL4)
    assert err.value.details == {"model_version_id": rig.id, "labels": TOOL4,
                                 "context_key": TOOL4_KEY}
    assert f"{rig.ref} (model version {rig.id}) has no context {TOOL4_KEY}" in str(err.value)
    assert "adapt one from support trials first" in str(err.value)


def test_a_lookup_of_another_versions_key_is_not_found(db: Database, version: ModelVersion,
                                                       rig: ModelVersion) -> None:
    make_context(db, version)
    with db.read() as s, pytest.raises(NotFoundError):
        get_context(session=s, model_version_id=rig.id, labels=TOOL4)


def test_labels_that_the_schema_does_not_declare_are_invalid(db: Database,
                                                             rig: ModelVersion) -> None:
    with db.read() as s, pytest.raises(InvalidError) as err:
        get_context(session=s, model_version_id=rig.id, surface="steel", tool="soft")
    assert str(err.value).startswith(f"context of {rig.ref}: missing label(s) ")
    assert err.value.details["extra"] == ["surface", "tool"]


def test_an_unknown_context_id_is_not_found_naming_it(db: Database) -> None:
    with db.read() as s:
        for lookup in (get_context_by_id, context_history):
            with pytest.raises(NotFoundError) as err:
                lookup(session=s, context_id=999)
            assert err.value.details == {"context_id": 999}
            assert "no context with id 999" in str(err.value)


def test_inference_finds_the_active_context_by_labels_or_id(db: Database,
                                                            rig: ModelVersion) -> None:
    made = add_context(db, rig, TOOL4)
    with db.read() as s:
        assert context_for_inference(session=s, model_version_id=rig.id, labels=TOOL4) == made
        assert context_for_inference(session=s, model_version_id=rig.id,
                                     context_id=made.id) == made


def test_inference_by_the_swabs_surface_and_tool(db: Database, version: ModelVersion) -> None:
    made = make_context(db, version, "wood", "hard")
    make_context(db, version, "wood", "soft")
    with db.read() as s:
        found = context_for_inference(session=s, model_version_id=version.id, surface="wood",
                                      tool="hard")
        assert found == made
        with pytest.raises(InvalidError, match="tool"):
            context_for_inference(session=s, model_version_id=version.id, surface="wood")


def test_inference_without_a_choice_is_invalid(db: Database, version: ModelVersion) -> None:
    make_context(db, version)
    with db.read() as s, pytest.raises(InvalidError) as err:
        context_for_inference(session=s, model_version_id=version.id)
    assert "choose a context by id, or by its labels" in str(err.value)
    assert "(surface and tool for the swab)" in str(err.value)


def test_inference_with_another_versions_context_names_both_versions(
        db: Database, version: ModelVersion, rig: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.read() as s, pytest.raises(ContextModelMismatchError) as err:
        context_for_inference(session=s, model_version_id=rig.id, context_id=ctx.id)
    assert err.value.details == {"context_id": ctx.id, "context_model_version_id": version.id,
                                 "requested_model_version_id": rig.id}
    assert (f"context {ctx.id} (surface=steel,tool=soft) belongs to {version.ref}, not to "
            f"model version id {rig.id}") in str(err.value)
    assert str(err.value).endswith(
        "only works with the backbone that produced it: adapt or re-adapt it for this version")


def test_inference_with_a_retired_context_is_a_conflict(db: Database,
                                                        version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s:
        retire_context(session=s, context_id=ctx.id, retired_by="ann")
    with db.read() as s:
        for choice in ({"context_id": ctx.id}, {"surface": "steel", "tool": "soft"}):
            with pytest.raises(ConflictError) as err:
                context_for_inference(session=s, model_version_id=version.id,
                                      **choice)  # type: ignore[arg-type]
            assert err.value.details == {"context_id": ctx.id}
            assert f"context {ctx.id} (surface=steel,tool=soft) is retired" in str(err.value)
            assert "adapt a new revision to use it again" in str(err.value)
        # Retired contexts are still found by key, for reading.
        found = get_context(session=s, model_version_id=version.id, surface="steel",
                            tool="soft")
    assert (found.status, found.retired_by) == ("retired", "ann")


def test_history_lists_every_revision_oldest_first_marking_the_current(
        db: Database, version: ModelVersion) -> None:
    made = [make_context(db, version, z=(float(i), 0.0, 0.0, 0.0), note=f"fit {i}")
            for i in range(3)]
    ctx = made[-1]
    other = make_context(db, version, "wood", "hard")
    with db.read() as s:
        history = context_history(session=s, context_id=ctx.id)
        assert [r.revision for r in context_history(session=s, context_id=other.id)] == [1]
    assert [(r.revision, r.z[0], r.note, r.is_current) for r in history] == [
        (1, 0.0, "fit 0", False), (2, 1.0, "fit 1", False), (3, 2.0, "fit 2", True)]
    assert {r.context_id for r in history} == {ctx.id}


def test_history_is_in_revision_order_whatever_order_the_rows_were_written(
        db: Database, version: ModelVersion) -> None:
    ctx = make_context(db, version)
    insert = text("INSERT INTO context_revisions (context_id, revision, source, z, "
                  "support_digests, note, created_at, created_by) VALUES (:c, :r, 'imported', "
                  "'[0, 0, 0, 0]', '[]', '', :now, 'loader')")
    with db.write() as s:  # a loader that wrote the newest revision first
        for r in (3, 2):
            s.execute(insert, {"c": ctx.id, "r": r, "now": ctx.created_at.replace(tzinfo=None)})
        s.execute(text("UPDATE contexts SET current_revision = 3 WHERE id = :c"), {"c": ctx.id})
    with db.read() as s:
        history = context_history(session=s, context_id=ctx.id)
    assert [(r.revision, r.is_current) for r in history] == [(1, False), (2, False), (3, True)]
