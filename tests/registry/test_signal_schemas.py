"""Versions carry their signal schema; their contexts are keyed by the schema's labels."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from registry.artifacts import LocalArtifactStore
from registry.contexts.service import (
    context_for_inference,
    context_history,
    get_context,
    list_contexts,
    retire_context,
)
from registry.contexts.transfer import export_contexts, import_contexts, parse_export
from registry.db import Database
from registry.errors import InvalidError, NotFoundError
from registry.models.entities import ModelVersion
from registry.models.service import get_model_version, list_models
from registry.services import Bundle, Registry
from signals import SWAB

from .factories import RIG, add_context, make_context, register_bundle, write_bundle

TOOL4 = {"instrument": "Tool_4_Maryland", "condition": "Pitch_2"}


@pytest.fixture
def rig(db: Database, store: LocalArtifactStore, tmp_path: Path) -> ModelVersion:
    """Register a version of the three-channel rig schema."""
    root = write_bundle(tmp_path / "rig", schema=RIG,
                        base_context={"instrument": "Tool_1", "condition": "Baseline"})
    return register_bundle(db, store, root)


def test_a_version_keeps_the_schema_of_its_artifact_set(db: Database, rig: ModelVersion) -> None:
    with db.read() as s:
        back = get_model_version(session=s, name="rig-lstm", ref=1)
    assert back == rig
    assert back.signal_schema == RIG.to_dict()
    assert back.signals == RIG
    assert back.base_context == {"instrument": "Tool_1", "condition": "Baseline"}
    assert [(f.name, f.unit) for f in back.features] == [
        ("jaw_angle", "rad"), ("motor_current", "A"), ("cable_tension", "N")]
    assert back.sample_rate_hz == 1000.0


def test_a_swab_era_artifact_set_is_a_swab_version(db: Database, store: LocalArtifactStore,
                                                   tmp_path: Path) -> None:
    v = register_bundle(db, store, write_bundle(tmp_path / "swab"), name="swab-lstm")
    assert v.signal_schema == SWAB.to_dict()
    assert v.signals == SWAB
    assert v.base_context == {}
    assert len(v.features) == 24
    assert v.sample_rate_hz == 300.0


def test_features_that_are_not_the_schema_channels_are_refused(
        db: Database, store: LocalArtifactStore, tmp_path: Path) -> None:
    registry = Registry(db, store)
    bundle = Bundle.from_dir(write_bundle(tmp_path / "rig", schema=RIG))
    wrong_unit = [{"name": c.name, "unit": c.unit} for c in RIG.channels]
    wrong_unit[1]["unit"] = "mA"
    with pytest.raises(InvalidError, match="motor_current") as err:
        registry.register_version(name="rig-lstm", bundle=bundle, created_by="t",
                                  metadata={"features": wrong_unit})
    assert err.value.details["field"] == "motor_current"
    swapped = [wrong_unit[0], {"name": "cable_tension", "unit": "N"},
               {"name": "motor_current", "unit": "A"}]
    with pytest.raises(InvalidError, match="cable_tension"):
        registry.register_version(name="rig-lstm", bundle=bundle, created_by="t",
                                  metadata={"features": swapped})
    assert registry.list_models() == []


def test_contexts_are_keyed_by_the_schema_labels(db: Database, rig: ModelVersion) -> None:
    first = add_context(db, rig, {"condition": "Pitch_2", "instrument": "Tool_4_Maryland"},
                        z=(1.0, 2.0, 3.0, 4.0))
    # Given in another order, the labels name the same context: stored in schema order.
    second = add_context(db, rig, TOOL4, z=(5.0, 6.0, 7.0, 8.0))
    assert first.id == second.id
    assert second.labels == TOOL4
    assert list(second.labels) == ["instrument", "condition"]
    assert second.context_key == "instrument=Tool_4_Maryland,condition=Pitch_2"
    assert (second.surface, second.tool) == (None, None)
    other = add_context(db, rig, {"instrument": "Tool_4_Maryland", "condition": "Baseline"})
    with db.read() as s:
        assert get_context(session=s, model_version_id=rig.id, labels=TOOL4).z == (
            5.0, 6.0, 7.0, 8.0)
        served = context_for_inference(session=s, model_version_id=rig.id, labels=TOOL4)
        assert served.current_revision == 2
        assert [r.z[0] for r in context_history(session=s, context_id=first.id)] == [1.0, 5.0]
        assert [c.id for c in list_contexts(session=s, model_version_id=rig.id)] == [
            other.id, first.id]  # by label values in schema order
        assert [c.id for c in list_contexts(session=s, labels={"condition": "Pitch_2"})] == [
            first.id]
        with pytest.raises(NotFoundError, match="Tool_9"):
            get_context(session=s, model_version_id=rig.id,
                        labels={"instrument": "Tool_9", "condition": "Pitch_2"})
    with db.write() as s:
        retired = retire_context(session=s, context_id=first.id, retired_by="ann")
    assert retired.labels == TOOL4
    with db.read() as s:
        assert [c.id for c in list_contexts(session=s, model_version_id=rig.id)] == [other.id]


@pytest.mark.parametrize(("labels", "field", "missing", "extra"), [
    ({"instrument": "Tool_4"}, "condition", ["condition"], []),
    ({**TOOL4, "jaw": "L"}, "jaw", [], ["jaw"]),
    ({"surface": "steel", "tool": "soft"}, "instrument", ["instrument", "condition"],
     ["surface", "tool"]),
    ({"instrument": "Tool 4", "condition": "Pitch_2"}, "instrument", [], []),
])
def test_a_missing_or_undeclared_label_is_refused_and_nothing_stored(
        db: Database, rig: ModelVersion, labels: dict[str, str], field: str, missing: list[str],
        extra: list[str]) -> None:
    with pytest.raises(InvalidError, match=field) as err:
        add_context(db, rig, labels)
    assert err.value.code == "invalid"
    assert err.value.details["field"] == field
    assert err.value.details.get("missing", []) == missing
    assert err.value.details.get("extra", []) == extra
    with db.read() as s:
        assert list_contexts(session=s, include_retired=True) == []
        with pytest.raises(InvalidError, match=field):
            context_for_inference(session=s, model_version_id=rig.id, labels=labels)


def test_surface_and_tool_are_the_swab_labels(db: Database, store: LocalArtifactStore,
                                              rig: ModelVersion) -> None:
    from .factories import make_version

    v = make_version(db, store)
    by_keywords = make_context(db, v, "steel", "soft")
    assert by_keywords.labels == {"surface": "steel", "tool": "soft"}
    assert by_keywords.context_key == "surface=steel,tool=soft"
    assert add_context(db, v, {"tool": "soft", "surface": "steel"}).id == by_keywords.id
    with db.read() as s:
        for kwargs in [{"labels": {"surface": "steel", "tool": "soft"}, "surface": "steel"},
                       {"surface": "steel"}, {"tool": "soft"}]:
            with pytest.raises(InvalidError):
                get_context(session=s, model_version_id=v.id, **kwargs)  # type: ignore[arg-type]
        # The rig's version declares no surface: refused, not merely not found.
        with pytest.raises(InvalidError, match="surface"):
            get_context(session=s, model_version_id=rig.id, surface="steel", tool="soft")


def test_versions_of_different_schemas_live_side_by_side(
        db: Database, store: LocalArtifactStore, rig: ModelVersion, tmp_path: Path) -> None:
    swab = register_bundle(db, store, write_bundle(tmp_path / "swab", seed="s"), name="swab")
    a = make_context(db, swab, "wood", "hard")
    b = add_context(db, rig, TOOL4)
    with db.read() as s:
        assert {m.name for m in list_models(session=s)} == {"swab", "rig-lstm"}
        assert [(c.id, c.model_name, c.context_key) for c in list_contexts(session=s)] == [
            (b.id, "rig-lstm", "instrument=Tool_4_Maryland,condition=Pitch_2"),
            (a.id, "swab", "surface=wood,tool=hard")]
        assert get_model_version(session=s, name="swab", ref=1).signals == SWAB
        assert get_model_version(session=s, name="rig-lstm", ref=1).signals == RIG
        with pytest.raises(InvalidError, match="instrument"):
            get_context(session=s, model_version_id=swab.id, labels=TOOL4)


def test_contexts_of_a_rig_version_export_and_import(db: Database, store: LocalArtifactStore,
                                                     rig: ModelVersion, tmp_path: Path) -> None:
    add_context(db, rig, TOOL4, z=(1.0, 2.0, 3.0, 4.0))
    add_context(db, rig, {"instrument": "Tool_1", "condition": "Baseline"})
    with db.read() as s:
        text = export_contexts(session=s, model_version_id=rig.id).model_dump_json()
        only = export_contexts(session=s, model_version_id=rig.id,
                               labels={"instrument": "Tool_4_Maryland"})
    doc = json.loads(text)
    assert doc["format_version"] == 2
    assert [c["labels"] for c in doc["contexts"]] == [
        {"instrument": "Tool_1", "condition": "Baseline"}, TOOL4]
    assert [c.labels for c in only.contexts] == [TOOL4]
    copy = register_bundle(db, store, tmp_path / "rig", name="rig-copy")  # the same backbone
    with db.write() as s:
        imported = import_contexts(session=s, document=parse_export(text), created_by="ann",
                                   target_ref="rig-copy@1")
    assert [(c.labels, c.model_version_id) for c in imported] == [
        ({"instrument": "Tool_1", "condition": "Baseline"}, copy.id), (TOOL4, copy.id)]
    assert imported[1].z == (1.0, 2.0, 3.0, 4.0)
    assert imported[1].current.source == "imported"
    # A document naming a label the target does not declare is refused as a whole.
    doc["contexts"][1]["labels"] = {**TOOL4, "jaw": "L"}
    with pytest.raises(InvalidError, match="jaw"), db.write() as s:
        import_contexts(session=s, document=parse_export(json.dumps(doc)), created_by="ann",
                        target_ref="rig-copy@1")
    with db.read() as s:
        assert [len(context_history(session=s, context_id=c.id)) for c in imported] == [1, 1]


def test_a_format_1_document_of_swab_contexts_still_imports(
        db: Database, store: LocalArtifactStore) -> None:
    from .factories import make_version

    v = make_version(db, store)
    make_context(db, v, "steel", "soft", z=(1.0, 2.0, 3.0, 4.0))
    with db.read() as s:
        doc = json.loads(export_contexts(session=s, model_version_id=v.id).model_dump_json())
    doc["format_version"] = 1
    for ctx in doc["contexts"]:
        labels = ctx.pop("labels")
        ctx["surface"], ctx["tool"] = labels["surface"], labels["tool"]
    with db.write() as s:
        (back,) = import_contexts(session=s, document=parse_export(json.dumps(doc)),
                                  created_by="ann")
    assert (back.surface, back.tool, back.current_revision) == ("steel", "soft", 2)
