"""The service API: each Registry method commits its own unit of work, then fires its hooks."""

from __future__ import annotations

import pytest

from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.errors import InvalidError, NotFoundError
from registry.models.service import list_versions
from registry.services import CommitHooks, Registry, Topic

from .factories import metadata, onnx_bytes


def test_hooks_fire_after_the_commit_with_what_changed(db: Database,
                                                       store: LocalArtifactStore) -> None:
    registry = Registry(db, store)
    seen: list[tuple[frozenset[Topic], list[int]]] = []

    def listener(changed: frozenset[Topic]) -> None:
        # Another session sees the change: the listener runs after COMMIT, not before.
        with db.read() as session:
            seen.append((changed, [v.version for v in list_versions(session=session,
                                                                    name="tf")]))

    registry.hooks.subscribe(listener)
    v = registry.register_graph(name="tf", artifacts={"model": onnx_bytes()},
                                metadata=metadata(), created_by="ann", alias="staging")
    assert seen == [(frozenset({"models"}), [1])]
    registry.set_alias(name="tf", alias="production", version=v.version, moved_by="ann")
    registry.create_api_key(name="ci", scopes=["read"], created_by="ann")
    assert [changed for changed, _ in seen] == [
        frozenset({"models"}), frozenset({"models"}), frozenset({"keys"})]
    registry.list_models()
    registry.resolve_model("tf@production")
    assert len(seen) == 3  # reads fire nothing


def test_a_failed_unit_of_work_is_rolled_back_and_fires_nothing(
        db: Database, store: LocalArtifactStore) -> None:
    registry = Registry(db, store)
    fired: list[frozenset[Topic]] = []
    registry.hooks.subscribe(fired.append)
    registry.register_graph(name="tf", artifacts={"model": onnx_bytes()}, metadata=metadata(),
                            created_by="ann")
    fired.clear()
    # The version is written, then the alias is refused: the whole unit is rolled back.
    with pytest.raises(InvalidError):
        registry.register_graph(name="tf", artifacts={"model": onnx_bytes(2.0)},
                                metadata=metadata(), created_by="ann", alias="7")
    with pytest.raises(NotFoundError):
        registry.rollback_alias(name="tf", alias="nope", moved_by="ann")
    assert fired == []
    assert [v.version for v in registry.list_versions("tf")] == [1]
    again = registry.register_graph(name="tf", artifacts={"model": onnx_bytes(2.0)},
                                    metadata=metadata(), created_by="ann")
    assert again.version == 2  # the refused unit did not use up a version number
    assert fired == [frozenset({"models"})]


def test_a_failing_listener_neither_undoes_the_commit_nor_silences_the_others() -> None:
    hooks = CommitHooks()
    calls: list[str] = []

    def broken(_changed: frozenset[Topic]) -> None:
        calls.append("broken")
        raise RuntimeError("listener bug")

    hooks.subscribe(broken)
    hooks.subscribe(lambda changed: calls.append(",".join(sorted(changed))))
    hooks.fire(["contexts", "models"])
    assert calls == ["broken", "contexts,models"]


def test_job_and_trial_units_of_work(db: Database, store: LocalArtifactStore) -> None:
    from registry.jobs.service import enqueue_job

    registry = Registry(db, store)
    fired: list[frozenset[Topic]] = []
    registry.hooks.subscribe(fired.append)
    v = registry.register_graph(name="tf", artifacts={"model": onnx_bytes()},
                                metadata=metadata(), created_by="ann")
    trial = registry.store_support_trial(data=b"t,q1\n0,1\n", filename="t.csv",
                                         surface="steel", tool="soft", uploaded_by="ann")
    assert registry.load_support_trial(trial.digest) == b"t,q1\n0,1\n"
    assert registry.find_support_trials([trial.digest, "0" * 64]) == {trial.digest: trial}
    with db.write() as session:
        job = enqueue_job(session=session, model_version_id=v.id, surface="steel",
                          tool="soft", inputs={"trials": [trial.digest]}, created_by="ann")
    assert registry.claim_next_job(worker="w1") == registry.get_job(job.id)
    assert registry.claim_next_job(worker="w2") is None
    assert registry.heartbeat(job_id=job.id, worker="w1").state == "running"
    assert registry.complete_job(job_id=job.id, result={"rmse_after": 1.0}).state == "succeeded"
    assert [j.id for j in registry.list_jobs(state="succeeded")] == [job.id]
    assert fired == [frozenset({"models"}), frozenset({"trials"}), frozenset({"jobs"}),
                     frozenset({"jobs"}), frozenset({"jobs"}), frozenset({"jobs"})]


def test_an_adaptation_is_queued_and_finished_as_units_of_work(
        db: Database, store: LocalArtifactStore) -> None:
    from collections.abc import Sequence

    from registry.services import (
        AdaptationInputs,
        AdaptOutcome,
        NewTrial,
        SupportTrial,
        get_context,
    )

    registry = Registry(db, store)
    v = registry.register_graph(name="tf", artifacts={"model": onnx_bytes()},
                                metadata=metadata(), created_by="ann")
    fired: list[frozenset[Topic]] = []
    registry.hooks.subscribe(fired.append)
    trials = [NewTrial(data=f"t,q1\n0,{i}\n".encode(), filename=f"t{i}.csv", n_rows=1)
              for i in range(2)]

    def refused(_stored: Sequence[SupportTrial]) -> AdaptationInputs:
        raise InvalidError("inputs refused after the trials were written")

    # The job is refused after its trials were stored: neither the trials nor a job remain.
    with pytest.raises(InvalidError):
        registry.enqueue_adaptation(model_version_id=v.id, surface="steel", tool="soft",
                                    trials=trials, created_by="ann", max_attempts=2,
                                    inputs=refused)
    assert registry.list_support_trials() == []
    assert registry.list_jobs() == []
    assert fired == []

    job = registry.enqueue_adaptation(
        model_version_id=v.id, surface="steel", tool="soft", trials=trials, created_by="ann",
        max_attempts=2, inputs=lambda stored: AdaptationInputs(
            model=v.ref, k=len(stored), trials=tuple(t.digest for t in stored)))
    stored = registry.list_support_trials()
    assert sorted(job.adaptation.trials) == sorted(t.digest for t in stored)
    assert len(stored) == 2
    assert job.state == "queued"
    assert fired == [frozenset({"trials", "jobs"})]

    seen: list[int | None] = []

    def listener(changed: frozenset[Topic]) -> None:
        # Another session already sees the new revision: the hook fires after COMMIT.
        if "contexts" in changed:
            with db.read() as session:
                ctx = get_context(session=session, model_version_id=v.id, surface="steel",
                                  tool="soft")
                seen.append(ctx.current.revision if ctx.current else None)

    registry.hooks.subscribe(listener)
    assert registry.claim_next_job(worker="w1") is not None
    done, ctx = registry.finish_adaptation(
        job_id=job.id, created_by="ann",
        outcome=AdaptOutcome(z=(0.5,) * v.d_z, rmse_before=2.0, rmse_after=1.0))
    assert done.state == "succeeded"
    assert ctx is not None
    assert ctx.current is not None
    assert seen == [ctx.current.revision]
    assert fired[-1] == frozenset({"jobs", "contexts"})
    assert registry.get_context(model_version_id=v.id, surface="steel", tool="soft") == ctx
