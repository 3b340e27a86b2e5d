"""A revert copies every field of the earlier revision into a new current one, and says so."""

from __future__ import annotations

import pytest

from registry.contexts.service import context_history, retire_context, revert_context
from registry.db import Database
from registry.errors import NotFoundError
from registry.models.entities import ModelVersion

from ..factories import digest_of, make_context
from .revisions import copied, full_revision, job_id


def test_a_revert_restores_every_field_of_the_earlier_revision(
        db: Database, version: ModelVersion) -> None:
    first = make_context(db, version, **full_revision(job_id=job_id(db, version)).model_dump())
    make_context(db, version, z=(9.0, 9.0, 9.0, 9.0), rmse_after=50.0, note="worse",
                 support_digests=(digest_of("other"),))
    with db.write() as s:
        back = revert_context(session=s, context_id=first.id, revision=1, reverted_by="ann")
        history = context_history(session=s, context_id=first.id)
    assert back.id == first.id
    assert (back.labels, back.context_key) == (first.labels, first.context_key)
    assert back.current_revision == back.current.revision == 3
    assert back.current.is_current
    assert copied(back.current) == copied(first.current)
    assert back.current.job_id is not None
    assert back.current.note == "reverted to revision 1"
    assert back.current.created_by == "ann"
    assert back.current.created_at >= history[1].created_at
    assert history[2] == back.current
    assert [(r.revision, r.is_current) for r in history] == [(1, False), (2, False), (3, True)]
    # The history stays append-only: the reverted-to and the reverted-from are unchanged.
    assert copied(history[0]) == copied(first.current)
    assert history[1].z == (9.0, 9.0, 9.0, 9.0)


def test_a_revert_to_a_revision_without_records_restores_none(
        db: Database, version: ModelVersion) -> None:
    bare = make_context(db, version, z=(1.0, 2.0, 3.0, 4.0))
    make_context(db, version, **full_revision().model_dump())
    with db.write() as s:
        back = revert_context(session=s, context_id=bare.id, revision=1, reverted_by="bob")
    assert copied(back.current) == copied(bare.current)
    assert (back.current.readout, back.current.validation) == (None, None)
    assert (back.current.rmse_before, back.current.rmse_after) == (None, None)
    assert back.current.source == "adapted"
    assert back.current.support_digests == ()


def test_a_revert_revives_a_retired_context(db: Database, version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s:
        retire_context(session=s, context_id=ctx.id, retired_by="ann")
        back = revert_context(session=s, context_id=ctx.id, revision=1, reverted_by="bob")
    assert (back.status, back.retired_at, back.retired_by) == ("active", None, None)
    assert back.current_revision == 2


def test_a_revert_to_a_missing_revision_is_not_found_naming_both(
        db: Database, version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s, pytest.raises(NotFoundError) as err:
        revert_context(session=s, context_id=ctx.id, revision=9, reverted_by="ann")
    assert err.value.details == {"context_id": ctx.id, "revision": 9}
    assert f"context {ctx.id} has no revision 9" in str(err.value)
    with db.read() as s:
        assert [r.revision for r in context_history(session=s, context_id=ctx.id)] == [1]


def test_a_revert_of_another_contexts_revision_number_is_not_found(
        db: Database, version: ModelVersion) -> None:
    one = make_context(db, version, "steel", "soft")
    make_context(db, version, "steel", "soft")
    other = make_context(db, version, "wood", "hard")
    with db.write() as s, pytest.raises(NotFoundError):
        revert_context(session=s, context_id=other.id, revision=2, reverted_by="ann")
    with db.write() as s:
        back = revert_context(session=s, context_id=one.id, revision=1, reverted_by="ann")
    assert back.id == one.id
