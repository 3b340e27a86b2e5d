"""What an import refuses: a malformed document (saying where), another backbone (naming both)."""

from __future__ import annotations

import json

import pytest

from registry.artifacts import LocalArtifactStore
from registry.contexts.transfer import (
    ContextExport,
    export_contexts,
    import_contexts,
    parse_export,
)
from registry.db import Database
from registry.errors import ContextModelMismatchError, InvalidError
from registry.models.entities import ModelVersion
from registry.models.service import register_model_version

from ..factories import make_context, make_version, metadata, onnx_bytes

STAMP = "2026-01-01T00:00:00Z"
MODEL = {"name": "m", "version": 1, "sha256": "a" * 64, "d_z": 4}


def _document(**fields: object) -> dict[str, object]:
    return {"format": "tipforce.contexts", "format_version": 2, "exported_at": STAMP,
            "model": MODEL, "contexts": [], **fields}


def test_a_valid_document_parses_from_text_bytes_or_a_mapping() -> None:
    doc = ContextExport.model_validate(_document())
    text = doc.model_dump_json()
    assert parse_export(text) == parse_export(text.encode()) == parse_export(_document()) == doc


def test_a_document_missing_a_field_names_it_and_counts_the_problems() -> None:
    missing = _document()
    del missing["model"]
    for given in (missing, json.dumps(missing).encode()):
        with pytest.raises(InvalidError, match=r"^not a valid context export: ") as err:
            parse_export(given)  # type: ignore[arg-type]
        assert "problem(s))" in str(err.value)
    with pytest.raises(InvalidError) as err:
        parse_export(missing)
    assert str(err.value) == "not a valid context export: model: Field required (1 problem(s))"


def test_a_bad_revision_field_is_named_by_its_path() -> None:
    revision = {"revision": 1, "source": "stolen", "z": [0.0] * 4, "created_at": STAMP,
                "created_by": "ann"}
    context = {"labels": {"surface": "steel", "tool": "soft"}, "status": "active",
               "revisions": [revision]}
    with pytest.raises(InvalidError) as err:
        parse_export(_document(contexts=[context], format_version=3))
    assert str(err.value).startswith("not a valid context export: format_version: ")
    assert str(err.value).endswith("(2 problem(s))")
    with pytest.raises(InvalidError, match=r"contexts\.0\.revisions\.0\.source: "):
        parse_export(_document(contexts=[context]))


def test_text_that_is_not_json_is_invalid() -> None:
    with pytest.raises(InvalidError, match="not a valid context export"):
        parse_export(b"not json")


def test_a_legacy_document_names_its_contexts_by_surface_and_tool() -> None:
    revision = {"revision": 1, "source": "adapted", "z": [0.0] * 4, "created_at": STAMP,
                "created_by": "ann"}
    doc = parse_export(_document(format_version=1, contexts=[
        {"surface": "steel", "tool": "soft", "status": "active", "revisions": [revision]}]))
    assert doc.contexts[0].labels == {"surface": "steel", "tool": "soft"}


def test_an_import_onto_another_graph_names_both_backbones(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    other = make_version(db, store, scale=3.0)
    make_context(db, version)
    with db.write() as s:
        doc = export_contexts(session=s, model_version_id=version.id)
        with pytest.raises(ContextModelMismatchError) as err:
            import_contexts(session=s, document=doc, created_by="ann", target_ref=other.ref)
    sha, target_sha = version.artifact().sha256, other.artifact().sha256
    assert err.value.details == {"exported_model": doc.model.model_dump(),
                                 "target": other.ref}
    assert (f"made for {version.ref} (ONNX sha256 {sha[:12]}…, d_z=4), but the target is "
            f"{other.ref} (sha256 {target_sha[:12]}…, d_z=4)") in str(err.value)
    assert ("a context works only with its own backbone: re-adapt from the support trials "
            "instead") in str(err.value)


def test_an_import_onto_the_same_graph_with_another_d_z_is_refused(
        db: Database, store: LocalArtifactStore, version: ModelVersion) -> None:
    make_context(db, version)
    with db.write() as s:
        wider = register_model_version(session=s, store=store, name="wider",
                                       artifacts={"model": onnx_bytes()},
                                       metadata=metadata(d_z=8), created_by="t")
        doc = export_contexts(session=s, model_version_id=version.id)
        with pytest.raises(ContextModelMismatchError, match="d_z=8"):
            import_contexts(session=s, document=doc, created_by="ann", target_ref=wider.ref)
