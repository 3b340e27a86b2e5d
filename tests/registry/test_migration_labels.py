"""The context-labels revision maps every swab row to labels and back, on both backends."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import Engine, MetaData, inspect, select

from registry import migrate
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from signals import SWAB, SignalSchema

from .conftest import BACKENDS
from .factories import RIG, digest_of, register_bundle, write_bundle

pytestmark = pytest.mark.parametrize("empty_engine", BACKENDS, indirect=True)

BEFORE = "b7d2e4f1a903"  # the revision before context labels
LABELS = "e5c1a7d3b942"
NOW = datetime(2026, 12, 20, 12, 0, tzinfo=UTC)
REGIMES = [("wood", "standard"), ("steel", "soft"), ("composite", "hard")]


def _tables(engine: Engine) -> MetaData:
    meta = MetaData()
    meta.reflect(bind=engine)
    return meta


def _seed_swab_rows(engine: Engine) -> None:
    """Write a model, its version, contexts, revisions, jobs and trials at the old schema."""
    t = _tables(engine).tables
    with engine.begin() as conn:
        conn.execute(t["registered_models"].insert(), [
            {"id": 1, "name": "tf", "latest_version": 1, "created_at": NOW}])
        conn.execute(t["model_versions"].insert(), [{
            "id": 1, "model_id": 1, "version": 1, "status": "ready", "architecture": "lstm_film",
            "config": {}, "features": [{"name": f, "unit": SWAB.units[f]}
                                       for f in SWAB.feature_names],
            "window_t": 64, "sample_rate_hz": 300.0,
            "normalisation": {"x_mean": [0.0] * 24, "x_std": [1.0] * 24, "y_mean": 0.0,
                              "y_std": 1.0},
            "fsr_calibration": {"coeffs": [1.0]}, "d_z": 2, "data_digest": digest_of("d"),
            "metrics": {}, "extra": {}, "description": "", "created_at": NOW,
            "created_by": "old"}])
        conn.execute(t["support_trials"].insert(), [{
            "digest": digest_of(f"{s}-{tl}"), "filename": f"{s}.csv", "file_format": "csv",
            "size_bytes": 1, "surface": s, "tool": tl, "n_rows": 1, "meta": {},
            "uploaded_at": NOW, "uploaded_by": "old"} for s, tl in REGIMES])
        conn.execute(t["adaptation_jobs"].insert(), [{
            "id": f"job{i}", "state": "succeeded", "model_version_id": 1, "surface": s,
            "tool": tl, "inputs": {"trials": [digest_of(f"{s}-{tl}")]}, "result": {},
            "attempts": 1, "max_attempts": 3, "created_at": NOW, "created_by": "old",
            "updated_at": NOW, "started_at": NOW, "finished_at": NOW}
            for i, (s, tl) in enumerate(REGIMES)])
        # Both halves of the deferred pointer go in one transaction.
        conn.execute(t["contexts"].insert(), [{
            "id": i + 1, "model_version_id": 1, "surface": s, "tool": tl, "status": "active",
            "current_revision": 1, "created_at": NOW, "created_by": "old"}
            for i, (s, tl) in enumerate(REGIMES)])
        conn.execute(t["context_revisions"].insert(), [{
            "context_id": i + 1, "revision": 1, "source": "adapted", "z": [0.1, 0.2],
            "support_digests": [digest_of(f"{s}-{tl}")], "job_id": f"job{i}", "note": "",
            "created_at": NOW, "created_by": "old"} for i, (s, tl) in enumerate(REGIMES)])


def _rows(engine: Engine, table: str, *columns: str) -> list[tuple[Any, ...]]:
    t = _tables(engine).tables[table]
    with engine.connect() as conn:
        return [tuple(r) for r in conn.execute(select(*(t.c[c] for c in columns))
                                               .order_by(*t.primary_key.columns))]


def _keys(table: str) -> list[tuple[Any, ...]]:
    labels = [({"surface": s, "tool": tl}, f"surface={s},tool={tl}") for s, tl in REGIMES]
    if table == "support_trials":  # ordered by digest
        order = sorted(range(3), key=lambda i: digest_of("-".join(REGIMES[i])))
        return [labels[i] for i in order]
    return labels


def test_swab_rows_upgrade_to_labels_and_downgrade_back(empty_engine: Engine) -> None:
    migrate.upgrade(empty_engine, BEFORE)
    _seed_swab_rows(empty_engine)
    before = {name: _rows(empty_engine, name, "surface", "tool")
              for name in ("contexts", "adaptation_jobs", "support_trials")}
    migrate.upgrade(empty_engine)
    assert migrate.current_revision(empty_engine) == migrate.head_revision(empty_engine)
    assert migrate.schema_diff(empty_engine) == []
    for name in ("contexts", "adaptation_jobs", "support_trials"):
        assert _rows(empty_engine, name, "labels", "context_key") == _keys(name), name
        columns = {c["name"] for c in inspect(empty_engine).get_columns(name)}
        assert {"surface", "tool"}.isdisjoint(columns)
    ((schema, base),) = _rows(empty_engine, "model_versions", "signal_schema", "base_context")
    assert SignalSchema.from_dict(schema).digest() == SWAB.digest()
    assert base == {}
    # Nothing else was lost: the revisions, their jobs and the pointer are intact.
    assert _rows(empty_engine, "context_revisions", "context_id", "revision", "job_id") == [
        (1, 1, "job0"), (2, 1, "job1"), (3, 1, "job2")]
    assert _rows(empty_engine, "contexts", "current_revision", "created_by") == [
        (1, "old")] * 3
    # ... and the registry reads the upgraded rows.
    db = Database(empty_engine)
    with db.read() as s:
        from registry.contexts.service import get_context

        ctx = get_context(session=s, model_version_id=1, surface="steel", tool="soft")
        assert (ctx.id, ctx.z, ctx.current.job_id) == (2, (0.1, 0.2), "job1")

    migrate.downgrade(empty_engine, BEFORE)
    assert migrate.current_revision(empty_engine) == BEFORE
    for name, rows in before.items():
        assert _rows(empty_engine, name, "surface", "tool") == rows, name
    uniques = {u["name"] for u in inspect(empty_engine).get_unique_constraints("contexts")}
    assert "uq_contexts_model_version_id_surface_tool" in uniques
    indexes = {i["name"] for i in inspect(empty_engine).get_indexes("support_trials")}
    assert "ix_support_trials_surface_tool" in indexes
    assert "signal_schema" not in {c["name"] for c in
                                   inspect(empty_engine).get_columns("model_versions")}


def test_a_downgrade_with_other_labels_is_refused_and_changes_nothing(
        empty_engine: Engine, tmp_path: Path) -> None:
    from .factories import add_context

    migrate.upgrade(empty_engine)
    db = Database(empty_engine)
    store = LocalArtifactStore(tmp_path / "artifacts")
    rig = register_bundle(db, store, write_bundle(tmp_path / "rig", schema=RIG))
    add_context(db, rig, {"instrument": "Tool_4", "condition": "Pitch_2"})
    with pytest.raises(RuntimeError, match="instrument=Tool_4,condition=Pitch_2"):
        migrate.downgrade(empty_engine, BEFORE)
    assert migrate.current_revision(empty_engine) == migrate.head_revision(empty_engine)
    assert _rows(empty_engine, "contexts", "context_key") == [
        ("instrument=Tool_4,condition=Pitch_2",)]
    assert migrate.schema_diff(empty_engine) == []
