"""Random sequences of job operations follow the state machine exactly (property test)."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.errors import InvalidTransitionError
from registry.jobs.service import (
    TRANSITIONS,
    cancel_job,
    claim_next_job,
    complete_job,
    enqueue_job,
    fail_job,
    get_job,
)
from registry.models.service import get_model_version, list_models

from .factories import make_version

ACTIONS = ("claim", "complete", "fail", "retry", "cancel")


def _expected(state: str, attempts: int, action: str, max_attempts: int) -> str | None:
    """Return the state the model predicts, or None when the action must be refused."""
    target = {"claim": "running", "complete": "succeeded", "fail": "failed",
              "cancel": "cancelled"}.get(action)
    if action == "retry":
        target = "queued" if state == "running" and attempts < max_attempts else "failed"
    assert target is not None
    return target if target in TRANSITIONS[state] else None


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(actions=st.lists(st.sampled_from(ACTIONS), min_size=1, max_size=8),
       max_attempts=st.integers(1, 3))
def test_operations_follow_the_transition_table(db: Database, store: LocalArtifactStore,
                                                actions: list[str], max_attempts: int) -> None:
    # The database lives across examples: register the model once.
    with db.read() as s:
        known = {m.name for m in list_models(session=s)}
    if "m" not in known:
        make_version(db, store, "m")
    with db.write() as s:
        vid = get_model_version(session=s, name="m").id
        job_id = enqueue_job(session=s, model_version_id=vid, surface="steel", tool="soft",
                             inputs={}, created_by="t", max_attempts=max_attempts).id
    state, attempts = "queued", 0
    for action in actions:
        expected = _expected(state, attempts, action, max_attempts)
        with db.write() as s:
            try:
                if action == "claim":
                    job = claim_next_job(session=s, worker="w")
                    got = job.state if job is not None else None
                elif action == "complete":
                    got = complete_job(session=s, job_id=job_id, result={}).state
                elif action in ("fail", "retry"):
                    got = fail_job(session=s, job_id=job_id, error="e",
                                   retry=action == "retry").state
                else:
                    got = cancel_job(session=s, job_id=job_id).state
            except InvalidTransitionError:
                got = None
        assert got == expected, (state, action)
        if got is not None:
            attempts += action == "claim"
            state = got
    with db.write() as s:
        job = get_job(session=s, job_id=job_id)
        assert (job.state, job.attempts) == (state, attempts)
        assert (job.finished_at is not None) == (state in ("succeeded", "failed", "cancelled"))
        if state in ("queued", "running"):  # leave the queue empty for the next example
            cancel_job(session=s, job_id=job_id)
