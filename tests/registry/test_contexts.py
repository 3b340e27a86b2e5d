"""Context bank: revisions, one current per key (schema-enforced), no lost update, mismatch."""

from __future__ import annotations

import multiprocessing
import threading
from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import text

from registry.artifacts import LocalArtifactStore
from registry.contexts.entities import NewRevision
from registry.contexts.service import (
    add_revision,
    context_for_inference,
    context_history,
    get_context,
    list_contexts,
    retire_context,
    revert_context,
)
from registry.db import Database
from registry.errors import ConflictError, ContextModelMismatchError, InvalidError, NotFoundError

from . import workers
from .factories import digest_of, make_context, make_version


def test_revisions_accumulate_and_the_latest_is_current(db: Database,
                                                         store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    first = make_context(db, v, z=(1.0, 2.0, 3.0, 4.0), source="pretrained")
    second = make_context(db, v, z=(0.5, 0.5, 0.5, 0.5), source="adapted", rmse_before=30.0,
                          rmse_after=9.5, support_digests=(digest_of("t1"), digest_of("t2")))
    assert first.id == second.id
    assert second.current is not None
    assert (second.current_revision, second.current.revision) == (2, 2)
    assert second.z == (0.5, 0.5, 0.5, 0.5)
    with db.read() as s:
        history = context_history(session=s, context_id=first.id)
    assert [(r.revision, r.source, r.is_current) for r in history] == [
        (1, "pretrained", False), (2, "adapted", True)]
    assert history[1].support_digests == (digest_of("t1"), digest_of("t2"))
    assert history[1].rmse_after == 9.5


def test_z_must_match_d_z_and_be_finite(db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store, d_z=4)
    for z in [(1.0, 2.0), (1.0, 2.0, 3.0, float("nan"))]:
        with pytest.raises(InvalidError) as err:
            make_context(db, v, z=z)
        assert err.value.code == "invalid"
    with pytest.raises(InvalidError):
        make_context(db, v, surface="Bad Surface")


def test_a_context_used_with_another_version_is_an_error(db: Database,
                                                         store: LocalArtifactStore) -> None:
    v1 = make_version(db, store)
    v2 = make_version(db, store, scale=2.0)
    ctx = make_context(db, v1)
    with db.read() as s:
        assert context_for_inference(session=s, model_version_id=v1.id, context_id=ctx.id).id \
            == ctx.id
        with pytest.raises(ContextModelMismatchError) as err:
            context_for_inference(session=s, model_version_id=v2.id, context_id=ctx.id)
        assert err.value.code == "context_model_mismatch"
        assert "tipforce-lstm@1" in str(err.value)
        with pytest.raises(NotFoundError):  # by key: v2 simply has no such context
            context_for_inference(session=s, model_version_id=v2.id, surface="steel",
                                  tool="soft")


def test_retired_contexts_are_not_served_until_adapted_again(db: Database,
                                                             store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    ctx = make_context(db, v)
    with db.write() as s:
        retired = retire_context(session=s, context_id=ctx.id, retired_by="ann")
    assert retired.status == "retired"
    assert retired.retired_by == "ann"
    with db.write() as s, pytest.raises(ConflictError):
        retire_context(session=s, context_id=ctx.id, retired_by="ann")
    with db.read() as s:
        assert list_contexts(session=s) == []
        assert len(list_contexts(session=s, include_retired=True)) == 1
        with pytest.raises(ConflictError):
            context_for_inference(session=s, model_version_id=v.id, context_id=ctx.id)
    revived = make_context(db, v)
    assert revived.status == "active"
    assert revived.retired_at is None
    assert revived.current_revision == 2


def test_the_schema_keeps_exactly_one_current_revision(db: Database,
                                                      store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    ctx = make_context(db, v)
    # The pointer must name an existing revision of this context (checked at commit) ...
    with pytest.raises(ConflictError, match="database refused"), db.write() as s:
        s.execute(text("UPDATE contexts SET current_revision = 7 WHERE id = :c"), {"c": ctx.id})
    # ... and revision numbers are unique per context.
    with pytest.raises(ConflictError, match="database refused"), db.write() as s:
        s.execute(text(
            "INSERT INTO context_revisions (context_id, revision, source, z, support_digests, "
            "note, created_at, created_by) VALUES (:c, 1, 'adapted', '[0,0,0,0]', '[]', '', "
            ":now, 'rogue')"), {"c": ctx.id, "now": ctx.created_at.replace(tzinfo=None)})
    with db.read() as s:
        assert get_context(session=s, model_version_id=v.id, surface="steel",
                           tool="soft").current_revision == 1


def test_revert_copies_an_earlier_revision_as_the_new_current(
        db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    make_context(db, v, z=(1.0, 1.0, 1.0, 1.0), rmse_after=5.0)
    ctx = make_context(db, v, z=(9.0, 9.0, 9.0, 9.0), rmse_after=50.0)
    with db.write() as s:
        back = revert_context(session=s, context_id=ctx.id, revision=1, reverted_by="ann")
        with pytest.raises(NotFoundError):
            revert_context(session=s, context_id=ctx.id, revision=9, reverted_by="ann")
    assert back.current_revision == 3
    assert back.z == (1.0, 1.0, 1.0, 1.0)
    assert back.current.note == "reverted to revision 1"
    assert back.current.rmse_after == 5.0


def _check_no_lost_update(db: Database, model_version_id: int, total: int) -> None:
    with db.read() as s:
        ctx = get_context(session=s, model_version_id=model_version_id, surface="steel",
                          tool="soft")
        history = context_history(session=s, context_id=ctx.id)
    assert [r.revision for r in history] == list(range(1, total + 1))
    assert [r.revision for r in history if r.is_current] == [total]
    assert ctx.current_revision == total
    assert ctx.current is not None
    assert ctx.current.revision == total


def test_concurrent_adaptations_keep_every_revision_threads(db: Database,
                                                            store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    barrier = threading.Barrier(4)

    def adapt(worker: int) -> list[int]:
        barrier.wait()
        out = []
        for i in range(5):
            with db.write() as s:
                ctx = add_revision(session=s, model_version_id=v.id, surface="steel",
                                   tool="soft", new=NewRevision(z=(worker, i, 0.0, 0.0)),
                                   created_by=f"t{worker}")
                assert ctx.current is not None
                out.append(ctx.current.revision)
        return out

    with ThreadPoolExecutor(max_workers=4) as pool:
        numbers = [n for ns in pool.map(adapt, range(4)) for n in ns]
    assert sorted(numbers) == list(range(1, 21))
    _check_no_lost_update(db, v.id, 20)


def test_concurrent_adaptations_keep_every_revision_processes(
        db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    url = db.engine.url.render_as_string(hide_password=False)
    schema = None
    if db.engine.dialect.name == "postgresql":
        with db.engine.connect() as conn:
            schema = conn.exec_driver_sql("SELECT current_schema()").scalar_one()
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        results = pool.starmap(workers.add_revisions, [(url, schema, v.id, 6, w)
                                                       for w in range(2)])
    assert sorted(n for ns in results for n in ns) == list(range(1, 13))
    _check_no_lost_update(db, v.id, 12)


@pytest.mark.parametrize("sql", [
    "UPDATE context_revisions SET z = '[9, 9, 9, 9]'",
    "DELETE FROM context_revisions",
    "UPDATE alias_events SET moved_by = 'someone else'",
    "DELETE FROM alias_events",
])
def test_history_tables_are_append_only(db: Database, store: LocalArtifactStore,
                                        sql: str) -> None:
    from registry.models.aliases import set_alias

    v = make_version(db, store)
    make_context(db, v)
    with db.write() as s:
        set_alias(session=s, name=v.name, alias="production", version=1, moved_by="ann")
    with pytest.raises(ConflictError, match="append-only"), db.write() as s:
        s.execute(text(sql))
