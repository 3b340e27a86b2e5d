"""Support trials are stored once by digest; re-adapt rebuilds contexts on a new version."""

from __future__ import annotations

import pytest

from registry.artifacts import LocalArtifactStore
from registry.contexts.flows import AdaptOutcome, AdaptRequest, readapt_plan
from registry.contexts.service import context_for_inference
from registry.db import Database
from registry.errors import ArtifactIntegrityError, InvalidError
from registry.models.entities import ModelVersion
from registry.services import Registry
from registry.trials.service import (
    list_support_trials,
    load_support_trial,
    store_support_trial,
)

from .factories import digest_of, make_context, make_version


def _upload(db: Database, store: LocalArtifactStore, data: bytes, name: str = "t.csv",
            surface: str = "steel", tool: str = "soft") -> str:
    with db.write() as s:
        return store_support_trial(session=s, store=store, data=data, filename=name,
                                   surface=surface, tool=tool, uploaded_by="ann", n_rows=300,
                                   meta={"trial_id": name}).digest


def test_uploads_are_deduplicated_by_content(db: Database, store: LocalArtifactStore) -> None:
    d1 = _upload(db, store, b"t,q1\n0,1\n", "first.csv")
    d2 = _upload(db, store, b"t,q1\n0,1\n", "again.csv")
    assert d1 == d2
    with db.read() as s:
        trials = list_support_trials(session=s, surface="steel")
        assert [t.filename for t in trials] == ["first.csv"]
        assert trials[0].n_rows == 300
        assert load_support_trial(session=s, store=store, digest=d1) == b"t,q1\n0,1\n"
    store.path_for(d1).write_bytes(b"tampered")
    with db.read() as s, pytest.raises(ArtifactIntegrityError):
        load_support_trial(session=s, store=store, digest=d1)


def test_bad_uploads_are_rejected(db: Database, store: LocalArtifactStore) -> None:
    with pytest.raises(InvalidError, match="empty"):
        _upload(db, store, b"")
    with pytest.raises(InvalidError, match=r"parquet or \.csv"):
        _upload(db, store, b"x", "trial.txt")


def test_readapt_rebuilds_every_context_with_stored_trials(db: Database,
                                                           store: LocalArtifactStore) -> None:
    old = make_version(db, store)
    new = make_version(db, store, scale=2.0, d_z=2)
    a, b = _upload(db, store, b"trial-a"), _upload(db, store, b"trial-b")
    make_context(db, old, "steel", "soft", support_digests=(a, b), source="adapted")
    make_context(db, old, "wood", "hard", source="pretrained")  # no trials: skipped
    make_context(db, old, "composite", "hard", support_digests=(digest_of("gone"),))
    plan = {(i.surface, i.tool): i for i in readapt_plan(db=db, model_version_id=old.id)}
    assert plan[("steel", "soft")].ready
    assert [t.digest for t in plan[("steel", "soft")].trials] == [a, b]
    assert plan[("composite", "hard")].missing_digests == (digest_of("gone"),)
    seen: list[AdaptRequest] = []

    def adapt(request: AdaptRequest) -> AdaptOutcome:
        seen.append(request)
        return AdaptOutcome(z=(0.25, -0.25), rmse_before=40.0, rmse_after=8.0)

    results = Registry(db, store).readapt(source_version_id=old.id, target_version_id=new.id,
                                          adapter=adapt, created_by="ann")
    status = {(r.surface, r.tool): r.status for r in results}
    assert status == {("steel", "soft"): "rebuilt", ("wood", "hard"): "skipped",
                      ("composite", "hard"): "skipped"}
    assert [t.digest for t, _ in seen[0].trials] == [a, b]
    assert seen[0].trials[0][1] == b"trial-a"
    assert seen[0].version.id == new.id
    with db.read() as s:
        ctx = context_for_inference(session=s, model_version_id=new.id, surface="steel",
                                    tool="soft")
    assert ctx.z == (0.25, -0.25)
    assert ctx.current is not None
    assert ctx.current.support_digests == (a, b)
    assert ctx.current.rmse_after == 8.0


def _two_contexts_to_readapt(db: Database, store: LocalArtifactStore
                             ) -> tuple[ModelVersion, ModelVersion]:
    """Return an old version with two contexts on one stored trial, and a new version."""
    old = make_version(db, store)
    new = make_version(db, store, scale=2.0)
    a = _upload(db, store, b"trial-a")
    make_context(db, old, "steel", "soft", support_digests=(a,))
    make_context(db, old, "wood", "soft", support_digests=(a,))
    return old, new


def test_readapt_reports_a_failing_adaptation_and_goes_on(db: Database,
                                                          store: LocalArtifactStore) -> None:
    old, new = _two_contexts_to_readapt(db, store)

    def adapt(request: AdaptRequest) -> AdaptOutcome:
        if request.surface == "steel":
            raise RuntimeError("diverged")
        return AdaptOutcome(z=(1.0, 1.0, 1.0, 1.0))

    results = Registry(db, store).readapt(source_version_id=old.id, target_version_id=new.id,
                                          adapter=adapt, created_by="ann")
    assert [(r.surface, r.status) for r in results] == [("steel", "failed"), ("wood", "rebuilt")]
    assert "diverged" in results[0].reason


def test_readapt_records_through_the_registry_and_its_hooks(db: Database,
                                                            store: LocalArtifactStore) -> None:
    old, new = _two_contexts_to_readapt(db, store)
    registry = Registry(db, store)
    told: list[set[str]] = []
    registry.hooks.subscribe(lambda topics: told.append(set(topics)))

    def adapt(request: AdaptRequest) -> AdaptOutcome:
        if request.surface == "wood":
            return AdaptOutcome(z=(0.0,) * 4, decision="rejected", reason="no better")
        return AdaptOutcome(z=(1.0, 1.0, 1.0, 1.0), rmse_before=9.0, rmse_after=3.0)

    results = registry.readapt(source_version_id=old.id, target_version_id=new.id,
                               adapter=adapt, created_by="ann")
    assert [(r.surface, r.status) for r in results] == [("steel", "rebuilt"),
                                                        ("wood", "rejected")]
    # One committed revision, one notice to the caches; the rejected context wrote nothing.
    assert told == [{"contexts"}]
    rebuilt = results[0].context
    assert rebuilt is not None
    assert rebuilt.current.note.startswith("re-adapted from context")
    assert rebuilt.current.rmse_after == 3.0
