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
