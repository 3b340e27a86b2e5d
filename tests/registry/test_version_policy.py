"""The version policy, the alias guard, tags and version deletion, on both backends.

Unversioned references follow ``@production`` (newest ready only without it); an alias move
that would drop contexts is refused with their keys unless forced; tags on versions and
contexts; deleting a version takes its contexts and jobs, keeps its number and its alias
history, and is refused while an alias points at it.
"""

from __future__ import annotations

import pytest
from sqlalchemy import text

from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.errors import ConflictError, InvalidError, NotFoundError
from registry.services import Registry

from .conftest import BACKENDS
from .factories import RIG, add_context, make_context, make_version, register_bundle, write_bundle

pytestmark = pytest.mark.parametrize("db", BACKENDS, indirect=True)


def test_unversioned_follows_production_then_newest_ready(db: Database,
                                                          store: LocalArtifactStore) -> None:
    reg = Registry(db, store)
    make_version(db, store, "m")
    make_version(db, store, "m")
    assert reg.get_model_version("m").version == 2  # no alias: newest ready
    reg.set_alias(name="m", alias="production", version=1, moved_by="t")
    make_version(db, store, "m")
    reg.set_alias(name="m", alias="staging", version=3, moved_by="t")
    assert reg.get_model_version("m").version == 1
    assert reg.resolve_model("m").version == 1
    assert reg.get_model_version("m", "latest").version == 3
    reg.delete_alias(name="m", alias="production", moved_by="t")
    assert reg.get_model_version("m").version == 3


def test_a_move_that_drops_contexts_is_refused_with_their_keys(db: Database,
                                                               store: LocalArtifactStore
                                                               ) -> None:
    reg = Registry(db, store)
    v1 = make_version(db, store, "m")
    v2 = make_version(db, store, "m")
    reg.set_alias(name="m", alias="production", version=1, moved_by="t")
    make_context(db, v1, "steel", "soft")
    make_context(db, v1, "composite", "hard")
    make_context(db, v2, "steel", "soft")
    with pytest.raises(ConflictError) as err:
        reg.set_alias(name="m", alias="production", version=2, moved_by="t")
    assert err.value.details["missing"] == ["surface=composite,tool=hard"]
    assert "--readapt" in err.value.message
    assert "force" in err.value.message
    assert reg.get_model_version("m", "production").version == 1  # unchanged
    event = reg.set_alias(name="m", alias="production", version=2, moved_by="t", force=True)
    assert (event.from_version, event.to_version) == (1, 2)
    make_context(db, v2, "wood", "hard")  # now v1 lacks one that v2 serves
    with pytest.raises(ConflictError) as err:
        reg.rollback_alias(name="m", alias="production", moved_by="t")
    assert err.value.details["missing"] == ["surface=wood,tool=hard"]
    assert reg.rollback_alias(name="m", alias="production", moved_by="t",
                              force=True).to_version == 1
    # A new alias, or one on a version with every context, moves freely.
    reg.set_alias(name="m", alias="staging", version=2, moved_by="t")


def test_promote_readapts_what_the_target_lacks(db: Database,
                                                store: LocalArtifactStore) -> None:
    from registry.contexts.flows import AdaptOutcome, AdaptRequest
    from registry.trials.service import store_support_trial

    reg = Registry(db, store)
    v1 = make_version(db, store, "m")
    make_version(db, store, "m")
    reg.set_alias(name="m", alias="production", version=1, moved_by="t")
    with db.write() as s:
        trial = store_support_trial(session=s, store=store, data=b"t,fsr\n0,1\n",
                                    filename="a.csv", uploaded_by="t", surface="steel",
                                    tool="soft", n_rows=1)
    make_context(db, v1, "steel", "soft", support_digests=(trial.digest,))
    make_context(db, v1, "wood", "hard")  # no stored trials: cannot be rebuilt
    seen: list[AdaptRequest] = []

    def adapt(request: AdaptRequest) -> AdaptOutcome:
        seen.append(request)
        return AdaptOutcome(z=(0.5,) * request.version.d_z)

    with pytest.raises(ConflictError) as err:  # wood × hard could not be rebuilt
        reg.promote(name="m", alias="production", version=2, moved_by="t", adapt=adapt)
    assert err.value.details["missing"] == ["surface=wood,tool=hard"]
    event, results = reg.promote(name="m", alias="production", version=2, moved_by="t",
                                 adapt=adapt, force=True)
    assert event.to_version == 2
    assert [(r.context_key, r.status) for r in results] == [
        ("surface=wood,tool=hard", "skipped")]  # steel × soft was rebuilt the first time
    assert seen[0].version.version == 2
    assert reg.get_context(model_version_id=reg.get_model_version("m", 2).id,
                           surface="steel", tool="soft").z == (0.5,) * 4


def test_tags_on_versions_and_contexts(db: Database, store: LocalArtifactStore) -> None:
    reg = Registry(db, store)
    v1 = make_version(db, store, "m")
    assert reg.set_version_tag(name="m", version=1, key="validated_by", value="ann",
                               set_by="t") == {"validated_by": "ann"}
    reg.set_version_tag(name="m", version=1, key="dataset", value="lab-3", set_by="t")
    reg.set_version_tag(name="m", version=1, key="validated_by", value="bob", set_by="t")
    assert reg.get_model_version("m", 1).tags == {"dataset": "lab-3", "validated_by": "bob"}
    assert reg.list_versions("m")[0].tags == {"dataset": "lab-3", "validated_by": "bob"}
    assert reg.delete_version_tag(name="m", version=1, key="dataset") == {
        "validated_by": "bob"}
    with pytest.raises(NotFoundError):
        reg.delete_version_tag(name="m", version=1, key="dataset")
    with pytest.raises(InvalidError):
        reg.set_version_tag(name="m", version=1, key="bad\nkey", value="", set_by="t")
    ctx = make_context(db, v1)
    assert reg.set_context_tag(context_id=ctx.id, key="ticket", value="T-7",
                               set_by="t").tags == {"ticket": "T-7"}
    assert reg.list_contexts(model_version_id=v1.id)[0].tags == {"ticket": "T-7"}
    assert reg.delete_context_tag(context_id=ctx.id, key="ticket").tags == {}


def test_delete_a_version_with_its_contexts_keeps_number_and_history(
        db: Database, store: LocalArtifactStore, tmp_path: object) -> None:
    reg = Registry(db, store)
    make_version(db, store, "m")
    v2 = make_version(db, store, "m")
    reg.set_alias(name="m", alias="production", version=1, moved_by="t")
    reg.set_alias(name="m", alias="staging", version=2, moved_by="t")
    ctx = make_context(db, v2)
    make_context(db, v2, "steel", "soft", z=(0.3,) * 4)  # a second revision
    reg.set_context_tag(context_id=ctx.id, key="k", value="v", set_by="t")
    reg.set_version_tag(name="m", version=2, key="k", value="v", set_by="t")
    with pytest.raises(ConflictError) as err:
        reg.delete_version(name="m", version=2, deleted_by="t")
    assert err.value.details["aliases"] == ["staging"]
    reg.delete_alias(name="m", alias="staging", moved_by="t")
    done = reg.delete_version(name="m", version=2, deleted_by="ann", note="bad export")
    assert (done.version, done.contexts, done.deleted_by) == (2, 1, "ann")
    with pytest.raises(NotFoundError):
        reg.get_model_version("m", 2)
    with pytest.raises(NotFoundError):
        reg.get_context_by_id(ctx.id)
    assert [e.to_version for e in reg.alias_history("m", "staging")] == [2, None]
    assert make_version(db, store, "m").version == 3  # numbers are never reused
    with db.read() as s:
        assert s.execute(text("SELECT count(*) FROM context_tags")).scalar() == 0
        assert s.execute(text("SELECT count(*) FROM model_version_tags")).scalar() == 0
    # History stays append-only for everything else.
    v1 = reg.get_model_version("m", 1)
    other = make_context(db, v1)
    with pytest.raises(ConflictError), db.write() as s:
        s.execute(text("DELETE FROM context_revisions WHERE context_id = :c"),
                  {"c": other.id})
    with pytest.raises(ConflictError), db.write() as s:
        s.execute(text("UPDATE alias_events SET note = 'x'"))


def test_a_rig_version_is_deleted_with_its_labelled_contexts(
        db: Database, store: LocalArtifactStore, tmp_path: object) -> None:
    from pathlib import Path

    reg = Registry(db, store)
    rig = register_bundle(db, store, write_bundle(Path(str(tmp_path)) / "rig", schema=RIG))
    add_context(db, rig, {"instrument": "Tool_4", "condition": "Pitch_2"})
    done = reg.delete_version(name=rig.name, version=rig.version, deleted_by="t")
    assert done.contexts == 1
    assert reg.list_contexts(include_retired=True) == []
