"""Export then import: every field of every revision, in order, onto the same backbone only."""

from __future__ import annotations

import json
import logging

import pytest
from sqlalchemy import text

from registry.artifacts import LocalArtifactStore
from registry.contexts.service import context_history, retire_context
from registry.contexts.transfer import export_contexts, import_contexts, parse_export
from registry.db import Database
from registry.models.entities import ModelVersion
from registry.models.service import register_model_version

from ..factories import make_context, make_version, metadata, onnx_bytes
from .revisions import DIGESTS, READOUT, VALIDATION, full_revision

EXPORTED = ("source", "z", "readout", "support_digests", "rmse_before", "rmse_after",
            "validation")


def _copy(db: Database, store: LocalArtifactStore) -> ModelVersion:
    """Register the same ONNX graph again, under another name (the same backbone)."""
    with db.write() as s:
        return register_model_version(session=s, store=store, name="copy",
                                      artifacts={"model": onnx_bytes()}, metadata=metadata(),
                                      created_by="t")


def test_an_export_writes_every_field_of_the_backbone_and_the_revision(
        db: Database, version: ModelVersion) -> None:
    ctx = make_context(db, version, **full_revision().model_dump())
    with db.read() as s:
        doc = export_contexts(session=s, model_version_id=version.id)
    data = json.loads(doc.model_dump_json())
    assert (data["format"], data["format_version"]) == ("tipforce.contexts", 2)
    assert data["model"] == {"name": version.name, "version": version.version,
                             "sha256": version.artifact("model").sha256, "d_z": 4}
    assert doc.exported_at >= ctx.created_at
    (exported,) = data["contexts"]
    assert (exported["labels"], exported["status"]) == ({"surface": "steel", "tool": "soft"},
                                                        "active")
    assert exported["revisions"] == [{
        "revision": 1, "source": "pretrained", "z": [1.5, -2.0, 0.25, 4.0],
        "readout": {"w": [0.5, -0.25, 1.0], "b": 2.5, "interval_adc": 24.0},
        "support_digests": list(DIGESTS), "rmse_before": 30.5, "rmse_after": 9.25,
        "validation": VALIDATION.to_json(), "note": "first fit",
        "created_at": ctx.current.created_at.isoformat().replace("+00:00", "Z"),
        "created_by": "tester"}]
    assert exported["revisions"][0]["validation"]["z+readout"] == 11.5


def test_a_round_trip_keeps_every_revision_and_field_and_says_where_from(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    steel = make_context(db, version, **full_revision().model_dump())
    make_context(db, version, z=(2.0,) * 4)
    wood = make_context(db, version, "wood", "hard", **full_revision(note="").model_dump())
    with db.read() as s:
        doc = parse_export(export_contexts(session=s, model_version_id=version.id,
                                           history=True).model_dump_json())
        originals = [context_history(session=s, context_id=c.id) for c in (steel, wood)]
    copy = _copy(db, store)
    with db.write() as s:
        imported = import_contexts(session=s, document=doc, created_by="ann",
                                   target_ref="copy@1")
        copies = [context_history(session=s, context_id=c.id) for c in imported]
    assert [(c.model_version_id, c.context_key, c.current_revision) for c in imported] == [
        (copy.id, "surface=steel,tool=soft", 2), (copy.id, "surface=wood,tool=hard", 1)]
    for original, copied in zip(originals, copies, strict=True):
        assert [r.model_dump(include=set(EXPORTED) - {"source"}) for r in copied] == [
            r.model_dump(include=set(EXPORTED) - {"source"}) for r in original]
        assert {(r.source, r.created_by, r.job_id) for r in copied} == {
            ("imported", "ann", None)}
    first = originals[0][0]
    assert copies[0][0].note == (
        f"imported from tipforce-lstm@1 revision 1 (pretrained by tester at "
        f"{first.created_at.isoformat()}); first fit")
    assert copies[0][1].note.startswith("imported from tipforce-lstm@1 revision 2 (adapted ")
    assert not copies[0][1].note.endswith(";")
    assert copies[1][0].note.endswith(f"at {originals[1][0].created_at.isoformat()})")
    assert (copies[0][0].readout, copies[0][0].validation) == (READOUT, VALIDATION)


def test_an_import_defaults_to_the_exported_version_and_logs_it(
        db: Database, version: ModelVersion, caplog: pytest.LogCaptureFixture) -> None:
    ctx = make_context(db, version)
    with db.write() as s:
        doc = export_contexts(session=s, model_version_id=version.id)
        with caplog.at_level(logging.INFO, logger="registry.contexts.transfer"):
            (back,) = import_contexts(session=s, document=doc, created_by="ann")
    assert (back.id, back.current_revision, back.current.source) == (ctx.id, 2, "imported")
    assert f"imported 1 context(s) into {version.ref}" in caplog.messages


def test_a_history_export_puts_the_current_revision_last(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    for x in (1.0, 2.0, 3.0):
        ctx = make_context(db, version, z=(x, 0.0, 0.0, 0.0))
    # A database written before reverts were copies: the pointer names an older revision.
    with db.write() as s:
        s.execute(text("UPDATE contexts SET current_revision = 2 WHERE id = :c"), {"c": ctx.id})
    with db.write() as s:
        doc = export_contexts(session=s, model_version_id=version.id, history=True)
        assert [r.revision for r in doc.contexts[0].revisions] == [1, 3, 2]
        assert [r.revision for r in export_contexts(
            session=s, model_version_id=version.id).contexts[0].revisions] == [2]
    _copy(db, store)
    with db.write() as s:
        (back,) = import_contexts(session=s, document=doc, created_by="ann",
                                  target_ref="copy@1")
    assert back.z == (2.0, 0.0, 0.0, 0.0)


def test_an_export_holds_only_the_versions_own_contexts(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    other = make_version(db, store, scale=2.0)
    make_context(db, other, "glass", "soft")
    make_context(db, version, "wood", "soft")
    with db.read() as s:
        doc = export_contexts(session=s, model_version_id=version.id, include_retired=True)
    assert [c.labels for c in doc.contexts] == [{"surface": "wood", "tool": "soft"}]


def test_exports_and_imports_keep_only_the_contexts_asked_for(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    made = [make_context(db, version, surface, tool)
            for surface, tool in [("steel", "soft"), ("steel", "hard"), ("wood", "soft")]]
    with db.write() as s:
        retire_context(session=s, context_id=made[1].id, retired_by="ann")
        everything = export_contexts(session=s, model_version_id=version.id,
                                     include_retired=True)
        assert [(c.labels["tool"], c.status) for c in everything.contexts] == [
            ("hard", "retired"), ("soft", "active"), ("soft", "active")]
        active = export_contexts(session=s, model_version_id=version.id)
        assert [c.labels for c in active.contexts] == [
            {"surface": "steel", "tool": "soft"}, {"surface": "wood", "tool": "soft"}]
        wood = export_contexts(session=s, model_version_id=version.id,
                               labels={"surface": "wood"})
        assert [c.labels["surface"] for c in wood.contexts] == ["wood"]
    _copy(db, store)
    with db.write() as s:
        steel = import_contexts(session=s, document=everything, created_by="ann",
                                target_ref="copy@1", labels={"surface": "steel"})
        assert [c.context_key for c in steel] == ["surface=steel,tool=hard",
                                                  "surface=steel,tool=soft"]
        soft_wood = import_contexts(session=s, document=everything, created_by="ann",
                                    target_ref="copy@1",
                                    labels={"surface": "wood", "tool": "soft"})
        assert [c.context_key for c in soft_wood] == ["surface=wood,tool=soft"]


def test_a_context_without_revisions_imports_nothing(db: Database,
                                                     version: ModelVersion) -> None:
    make_context(db, version)
    with db.write() as s:
        doc = export_contexts(session=s, model_version_id=version.id)
        empty = doc.model_copy(update={"contexts": (
            doc.contexts[0].model_copy(update={"revisions": ()}),)})
        assert import_contexts(session=s, document=empty, created_by="ann") == []
