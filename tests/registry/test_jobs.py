"""Adaptation jobs: validated transitions, one claim per job, recovery after a dead worker."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from datetime import timedelta

import pytest
from sqlalchemy import update

from registry.artifacts import LocalArtifactStore
from registry.base import utcnow
from registry.db import Database
from registry.errors import InvalidError, InvalidTransitionError, NotFoundError
from registry.jobs.orm import AdaptationJobRow
from registry.jobs.service import (
    cancel_job,
    claim_next_job,
    complete_job,
    enqueue_job,
    fail_job,
    get_job,
    heartbeat,
    list_jobs,
    recover_stale_jobs,
)
from registry.models.entities import ModelVersion
from registry.trials.orm import SupportTrialRow

from .factories import make_version


@pytest.fixture
def version(db: Database, store: LocalArtifactStore) -> ModelVersion:
    return make_version(db, store)


def _enqueue(db: Database, version: ModelVersion, max_attempts: int = 3) -> str:
    with db.write() as s:
        if s.get(SupportTrialRow, "a" * 64) is None:
            s.add(SupportTrialRow(digest="a" * 64, filename="a.csv", file_format="csv",
                                  size_bytes=1, surface="steel", tool="soft", n_rows=None,
                                  meta={}, uploaded_at=utcnow(), uploaded_by="ann"))
        return enqueue_job(session=s, model_version_id=version.id, surface="steel", tool="soft",
                           inputs={"mode": "z", "trials": ["a" * 64]}, created_by="ann",
                           max_attempts=max_attempts).id


def test_a_job_runs_from_queued_to_succeeded(db: Database, version: ModelVersion) -> None:
    job_id = _enqueue(db, version)
    with db.write() as s:
        job = claim_next_job(session=s, worker="w1")
    assert job is not None
    assert (job.id, job.state, job.attempts, job.worker) == (job_id, "running", 1, "w1")
    with db.write() as s:
        heartbeat(session=s, job_id=job_id, worker="w1")
        done = complete_job(session=s, job_id=job_id, result={"rmse_after": 7.0})
    assert done.state == "succeeded"
    assert done.result == {"rmse_after": 7.0}
    assert done.finished_at is not None
    assert done.started_at is not None
    with db.write() as s:
        assert claim_next_job(session=s, worker="w1") is None
        with pytest.raises(InvalidTransitionError) as err:
            cancel_job(session=s, job_id=job_id)
    assert err.value.code == "invalid_transition"


def test_invalid_transitions_are_refused(db: Database, version: ModelVersion) -> None:
    job_id = _enqueue(db, version)
    with db.write() as s, pytest.raises(InvalidTransitionError, match="queued"):
        complete_job(session=s, job_id=job_id, result={})
    with db.write() as s:
        assert cancel_job(session=s, job_id=job_id).state == "cancelled"
    with db.write() as s:
        assert claim_next_job(session=s, worker="w") is None  # cancelled jobs are not claimed
        with pytest.raises(InvalidTransitionError, match="final"):
            fail_job(session=s, job_id=job_id, error="x")
    with db.read() as s, pytest.raises(NotFoundError):
        get_job(session=s, job_id="nope")


def test_failures_are_retried_until_attempts_run_out(db: Database, version: ModelVersion) -> None:
    job_id = _enqueue(db, version, max_attempts=2)
    states = []
    for _ in range(2):
        with db.write() as s:
            assert claim_next_job(session=s, worker="w") is not None
            states.append(fail_job(session=s, job_id=job_id, error="boom", retry=True).state)
    assert states == ["queued", "failed"]
    with db.read() as s:
        job = get_job(session=s, job_id=job_id)
    assert (job.attempts, job.error) == (2, "boom")


def test_jobs_are_claimed_oldest_first_and_each_once(db: Database,
                                                     version: ModelVersion) -> None:
    ids = [_enqueue(db, version) for _ in range(12)]
    claimed: list[str] = []
    lock = threading.Lock()
    barrier = threading.Barrier(4)

    def work(worker: int) -> None:
        barrier.wait()
        while True:
            with db.write() as s:
                job = claim_next_job(session=s, worker=f"w{worker}")
            if job is None:
                return
            with lock:
                claimed.append(job.id)

    with ThreadPoolExecutor(max_workers=4) as pool:
        list(pool.map(work, range(4)))
    assert sorted(claimed) == sorted(ids)
    assert len(claimed) == len(set(claimed))
    with db.read() as s:
        assert {j.state for j in list_jobs(session=s)} == {"running"}
        assert list_jobs(session=s, state="queued") == []


def test_jobs_left_running_by_a_dead_worker_are_retried_or_failed(
        db: Database, version: ModelVersion) -> None:
    retry_id = _enqueue(db, version, max_attempts=2)
    last_id = _enqueue(db, version, max_attempts=1)
    fresh_id = _enqueue(db, version)
    with db.write() as s:
        for _ in range(3):
            claim_next_job(session=s, worker="dead-worker")
        # Two of them last beat ten minutes ago; the third is still alive.
        s.execute(update(AdaptationJobRow).where(AdaptationJobRow.id.in_([retry_id, last_id]))
                  .values(heartbeat_at=utcnow() - timedelta(minutes=10)))
    with db.write() as s:
        recovered = {j.id: j for j in recover_stale_jobs(session=s,
                                                         stale_after=timedelta(minutes=1))}
    assert set(recovered) == {retry_id, last_id}
    assert recovered[retry_id].state == "queued"
    assert recovered[last_id].state == "failed"
    assert "dead-worker" in (recovered[last_id].error or "")
    with db.write() as s:  # at start-up of a single process every running job is stale
        (restarted,) = recover_stale_jobs(session=s)
    assert restarted.id == fresh_id
    assert restarted.state == "queued"


def test_finishing_an_adaptation_records_the_revision_with_the_job(
        db: Database, version: ModelVersion) -> None:
    from registry.contexts.flows import AdaptOutcome
    from registry.contexts.service import list_contexts
    from registry.jobs.flows import finish_adaptation

    job_id = _enqueue(db, version)
    with db.write() as s:
        claim_next_job(session=s, worker="w")
        job, ctx = finish_adaptation(
            session=s, job_id=job_id, created_by="w",
            outcome=AdaptOutcome(z=(1.0, 2.0, 3.0, 4.0), rmse_before=30.0, rmse_after=6.0))
    assert job.state == "succeeded"
    assert job.result == {"context_id": ctx.id, "revision": 1, "rmse_before": 30.0,
                          "rmse_after": 6.0}
    assert ctx.current is not None
    assert ctx.current.job_id == job_id
    assert ctx.current.support_digests == ("a" * 64,)
    # A job cancelled while it ran leaves no revision behind.
    other = _enqueue(db, version)
    with db.write() as s:
        claim_next_job(session=s, worker="w")
        cancel_job(session=s, job_id=other)
    with pytest.raises(InvalidTransitionError), db.write() as s:
        finish_adaptation(session=s, job_id=other, created_by="w",
                          outcome=AdaptOutcome(z=(0.0, 0.0, 0.0, 0.0)))
    with db.read() as s:
        (only,) = list_contexts(session=s)
    assert only.current_revision == 1


def test_jobs_need_stored_trials(db: Database, version: ModelVersion) -> None:
    with db.write() as s, pytest.raises(NotFoundError, match="not stored"):
        enqueue_job(session=s, model_version_id=version.id, surface="steel", tool="soft",
                    inputs={"trials": ["b" * 64]}, created_by="ann")


def test_trials_may_be_listed_as_mappings_with_a_digest(db: Database,
                                                        version: ModelVersion) -> None:
    _enqueue(db, version)  # stores trial a…a
    with db.write() as s:
        job = enqueue_job(session=s, model_version_id=version.id, surface="steel", tool="soft",
                          inputs={"trials": [{"digest": "a" * 64, "filename": "a.csv"}]},
                          created_by="ann")
        with pytest.raises(InvalidError):
            enqueue_job(session=s, model_version_id=version.id, surface="steel", tool="soft",
                        inputs={"trials": [{"name": "a.csv"}]}, created_by="ann")
    assert job.inputs["trials"][0]["filename"] == "a.csv"


def test_only_the_owning_worker_may_heartbeat(db: Database, version: ModelVersion) -> None:
    job_id = _enqueue(db, version)
    with db.write() as s:
        claim_next_job(session=s, worker="w1")
    with db.write() as s, pytest.raises(InvalidTransitionError, match="no longer owns"):
        heartbeat(session=s, job_id=job_id, worker="w2")
