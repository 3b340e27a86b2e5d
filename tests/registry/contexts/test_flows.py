"""Re-adapt's plan (which contexts, which stored trials) and the one place adaptations record."""

from __future__ import annotations

import pytest

from registry.artifacts import LocalArtifactStore
from registry.contexts.flows import AdaptOutcome, readapt_plan, record_adaptation
from registry.contexts.service import retire_context
from registry.db import Database
from registry.models.entities import ModelVersion
from registry.trials.service import store_support_trial

from ..factories import digest_of, make_context
from .revisions import READOUT, VALIDATION, copied, job_id


def _trial(db: Database, store: LocalArtifactStore, data: bytes) -> str:
    with db.write() as s:
        return store_support_trial(session=s, store=store, data=data, filename="t.csv",
                                   surface="steel", tool="soft", uploaded_by="ann").digest


@pytest.fixture
def trials(db: Database, store: LocalArtifactStore) -> tuple[str, str]:
    """Store two support trials (the second first) and return their digests."""
    second = _trial(db, store, b"second")
    return _trial(db, store, b"first"), second


def test_the_plan_lists_each_active_context_with_its_stored_trials_in_order(
        db: Database, version: ModelVersion, trials: tuple[str, str]) -> None:
    lost = digest_of("never uploaded")
    steel = make_context(db, version, "steel", "soft", support_digests=(trials[0],))
    steel = make_context(db, version, "steel", "soft",
                         support_digests=(trials[1], lost, trials[0]))
    wood = make_context(db, version, "wood", "soft")
    gone = make_context(db, version, "alu", "soft", support_digests=trials)
    with db.write() as s:
        retire_context(session=s, context_id=gone.id, retired_by="ann")
    plan = readapt_plan(db=db, model_version_id=version.id)
    assert [(i.context_id, i.context_key, i.labels, i.revision) for i in plan] == [
        (steel.id, "surface=steel,tool=soft", {"surface": "steel", "tool": "soft"}, 2),
        (wood.id, "surface=wood,tool=soft", {"surface": "wood", "tool": "soft"}, 1)]
    assert [t.digest for t in plan[0].trials] == [trials[1], trials[0]]
    assert plan[0].missing_digests == (lost,)
    assert (plan[1].trials, plan[1].missing_digests) == ((), ())
    assert [i.ready for i in plan] == [False, False]


def test_the_plan_keeps_the_contexts_with_the_labels_or_keys_asked_for(
        db: Database, version: ModelVersion, trials: tuple[str, str]) -> None:
    for surface in ("steel", "wood", "alu"):
        make_context(db, version, surface, "soft", support_digests=trials)
    plan = readapt_plan(db=db, model_version_id=version.id, labels={"surface": "wood"})
    assert [i.context_key for i in plan] == ["surface=wood,tool=soft"]
    assert plan[0].ready
    keyed = readapt_plan(db=db, model_version_id=version.id,
                         keys={"surface=alu,tool=soft", "surface=steel,tool=soft"})
    assert [i.context_key for i in keyed] == ["surface=alu,tool=soft",
                                              "surface=steel,tool=soft"]
    assert readapt_plan(db=db, model_version_id=version.id, keys=()) == []


def test_an_adaptation_is_recorded_with_every_figure_the_outcome_has(
        db: Database, version: ModelVersion, trials: tuple[str, str]) -> None:
    job = job_id(db, version)
    outcome = AdaptOutcome(z=(0.5, 0.25, -1.0, 2.0), readout=READOUT, rmse_before=20.5,
                           rmse_after=7.25, validation=VALIDATION, mode="z+readout")
    with db.write() as s:
        ctx = record_adaptation(session=s, model_version_id=version.id,
                                labels={"surface": "steel", "tool": "soft"}, outcome=outcome,
                                support_digests=trials, created_by="worker", note="job fit",
                                job_id=job)
    assert copied(ctx.current) == {
        "z": outcome.z, "source": "adapted", "readout": READOUT, "support_digests": trials,
        "rmse_before": 20.5, "rmse_after": 7.25, "validation": VALIDATION, "job_id": job}
    assert (ctx.current.note, ctx.current.created_by, ctx.created_by) == (
        "job fit", "worker", "worker")
    assert ctx.labels == {"surface": "steel", "tool": "soft"}
    with db.write() as s:
        again = record_adaptation(session=s, model_version_id=version.id,
                                  labels={"surface": "steel", "tool": "soft"},
                                  outcome=AdaptOutcome(z=(0.0,) * 4), support_digests=(),
                                  created_by="cli", note="")
    assert (again.current_revision, again.current.job_id, again.current.readout) == (
        2, None, None)
