"""The adaptation's typed records: rows written as dicts before they existed read unchanged,
and what is stored now is the same JSON (SQLite and PostgreSQL)."""

from __future__ import annotations

from sqlalchemy import select

from registry.artifacts import LocalArtifactStore
from registry.contexts.orm import ContextRevisionRow
from registry.contexts.records import Readout, Validation
from registry.contexts.service import get_context, revert_context
from registry.db import Database

from .factories import make_context, make_version

#: What the gate stored before the records were typed (``Validation.as_dict``).
OLD_VALIDATION = {"z0": 41.5, "current": None, "z": 12.25, "z+readout": 11.5, "folds": 3,
                  "margin": 0.03, "current_trials": 0, "new_on_current_trials": None}
OLD_READOUT = {"w": [0.5, -0.25, 1.0], "b": 2.5}


def _stored(db: Database, context_id: int) -> list[tuple[object, object]]:
    with db.read() as s:
        return [(r.readout, r.validation) for r in s.scalars(
            select(ContextRevisionRow).where(ContextRevisionRow.context_id == context_id)
            .order_by(ContextRevisionRow.revision))]


def test_records_store_the_json_the_dicts_did(db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    ctx = make_context(db, v, readout=Readout.model_validate(OLD_READOUT),
                       validation=Validation.model_validate(OLD_VALIDATION))
    assert _stored(db, ctx.id) == [(OLD_READOUT, OLD_VALIDATION)]
    assert ctx.current.readout == Readout(w=(0.5, -0.25, 1.0), b=2.5)
    assert ctx.current.validation is not None
    assert ctx.current.validation.z_readout == 11.5
    assert ctx.current.validation.of("z+readout") == 11.5


def test_dicts_still_record_and_old_rows_read(db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    # A row of an older version: fewer figures, and a readout with its conformal interval.
    older = {k: OLD_VALIDATION[k] for k in ("z0", "current", "z", "z+readout", "folds",
                                            "margin")}
    ctx = make_context(db, v, readout={**OLD_READOUT, "interval_adc": 24.0},
                       validation=older)
    assert _stored(db, ctx.id) == [({**OLD_READOUT, "interval_adc": 24.0},
                                    {**older, "current_trials": 0,
                                     "new_on_current_trials": None})]
    with db.read() as s:
        back = get_context(session=s, model_version_id=v.id, surface="steel", tool="soft")
    assert back.current.readout is not None
    assert back.current.readout.interval_adc == 24.0
    assert back.current.validation == Validation.model_validate(older)


def test_unknown_keys_survive_a_revert(db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store)
    later = {**OLD_VALIDATION, "added_later": 7}
    first = make_context(db, v, readout={**OLD_READOUT, "kind": "linear"}, validation=later)
    make_context(db, v)
    with db.write() as s:
        revert_context(session=s, context_id=first.id, revision=1, reverted_by="tester")
    rows = _stored(db, first.id)
    assert rows[0] == rows[2] == ({**OLD_READOUT, "kind": "linear"}, later)
