"""Contexts export as JSON and import back onto the same backbone only."""

from __future__ import annotations

import json

import pytest

from registry.artifacts import LocalArtifactStore
from registry.contexts.service import context_history, list_contexts, retire_context
from registry.contexts.transfer import export_contexts, import_contexts, parse_export
from registry.db import Database
from registry.errors import ConflictError, ContextModelMismatchError, InvalidError
from registry.models.entities import ModelVersion
from registry.models.service import register_model_version

from .factories import digest_of, make_context, make_version, metadata, onnx_bytes


def _export(db: Database, v: ModelVersion, **kw: bool) -> str:
    with db.read() as s:
        return export_contexts(session=s, model_version_id=v.id, **kw).model_dump_json()


def test_export_then_import_onto_the_same_backbone(db: Database,
                                                   store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    make_context(db, v, "steel", "soft", z=(1.0, 2.0, 3.0, 4.0), rmse_before=20.0,
                 rmse_after=5.0, support_digests=(digest_of("a"),))
    make_context(db, v, "steel", "soft", z=(1.5, 2.5, 3.5, 4.5))
    make_context(db, v, "wood", "hard")
    text = _export(db, v)
    doc = json.loads(text)
    assert doc["format"] == "tipforce.contexts"
    assert doc["model"]["sha256"] == v.artifact().sha256
    assert [len(c["revisions"]) for c in doc["contexts"]] == [1, 1]
    # The same ONNX registered again (e.g. another registry) is the same backbone.
    with db.write() as s:
        v2 = register_model_version(session=s, store=store, name="copy",
                                    artifacts={"model": onnx_bytes()}, metadata=metadata(),
                                    created_by="t")
        imported = import_contexts(session=s, document=parse_export(text), created_by="ann",
                                   target_ref="copy@1")
    assert [(c.surface, c.tool, c.model_version_id) for c in imported] == [
        ("steel", "soft", v2.id), ("wood", "hard", v2.id)]
    assert imported[0].current is not None
    assert imported[0].current.source == "imported"
    assert imported[0].z == (1.5, 2.5, 3.5, 4.5)
    assert "imported from tipforce-lstm@1 revision 2" in imported[0].current.note


def test_history_export_keeps_order_and_makes_the_same_revision_current(
        db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    for z0 in (1.0, 2.0, 3.0):
        make_context(db, v, z=(z0, 0.0, 0.0, 0.0))
    doc = parse_export(_export(db, v, history=True))
    assert [r.revision for r in doc.contexts[0].revisions] == [1, 2, 3]
    with db.write() as s:
        ctx = list_contexts(session=s)[0]
        retire_context(session=s, context_id=ctx.id, retired_by="x")
        (back,) = import_contexts(session=s, document=doc, created_by="ann", revive=True)
        history = context_history(session=s, context_id=back.id)
    assert back.z == (3.0, 0.0, 0.0, 0.0)
    assert back.status == "active"
    assert len(history) == 6


def test_an_import_onto_a_retired_context_is_refused_and_writes_nothing(
        db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    make_context(db, v, "steel", "soft", z=(1.0, 0.0, 0.0, 0.0))
    make_context(db, v, "wood", "hard", z=(2.0, 0.0, 0.0, 0.0))
    make_context(db, v, "composite", "hard", z=(3.0, 0.0, 0.0, 0.0))
    doc = parse_export(_export(db, v))
    with db.write() as s:
        gone = [c for c in list_contexts(session=s) if c.tool == "hard"]
        for c in gone:
            retire_context(session=s, context_id=c.id, retired_by="ops")
    keys = [c.context_key for c in sorted(gone, key=lambda c: c.surface)]
    with db.write() as s, pytest.raises(ConflictError) as err:
        import_contexts(session=s, document=doc, created_by="ann")
    assert err.value.code == "conflict"  # 409 (app/errors.py)
    assert err.value.message == (
        f"2 of these contexts are retired in tipforce-lstm@1: {keys[0]}, {keys[1]}; importing "
        "would serve them again. Import with revive (--revive) to do that, or leave them out "
        "(--context)")
    assert err.value.details["retired"] == keys
    with db.read() as s:  # the active one was not touched either
        after = {c.surface: (c.status, c.current_revision) for c in
                 list_contexts(session=s, include_retired=True)}
    assert after == {"steel": ("active", 1), "wood": ("retired", 1),
                     "composite": ("retired", 1)}


def test_a_context_retired_in_the_document_is_imported_retired(
        db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    make_context(db, v, "steel", "soft")
    with db.write() as s:
        retire_context(session=s, context_id=list_contexts(session=s)[0].id, retired_by="ops")
    doc = parse_export(_export(db, v, include_retired=True))
    assert [c.status for c in doc.contexts] == ["retired"]
    with db.write() as s:
        v2 = register_model_version(session=s, store=store, name="copy",
                                    artifacts={"model": onnx_bytes()}, metadata=metadata(),
                                    created_by="t")
        (back,) = import_contexts(session=s, document=doc, created_by="ann", target_ref="copy@1")
    assert (back.model_version_id, back.status, back.retired_by) == (v2.id, "retired", "ann")


def test_import_onto_another_backbone_is_refused(db: Database, store: LocalArtifactStore) -> None:
    v1 = make_version(db, store)
    make_version(db, store, scale=3.0)  # version 2: different ONNX bytes
    make_context(db, v1)
    doc = parse_export(_export(db, v1))
    with db.write() as s, pytest.raises(ContextModelMismatchError) as err:
        import_contexts(session=s, document=doc, created_by="ann", target_ref="tipforce-lstm@2")
    assert err.value.code == "context_model_mismatch"


def test_malformed_documents_say_what_is_wrong() -> None:
    with pytest.raises(InvalidError, match="model"):
        parse_export(b'{"format": "tipforce.contexts", "format_version": 1, '
                     b'"exported_at": "2026-01-01T00:00:00Z", "contexts": []}')
    with pytest.raises(InvalidError):
        parse_export(b"not json")
