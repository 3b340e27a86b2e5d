"""Jobs, support trials and re-adapt name their context by labels, checked against schemas."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest

from registry.artifacts import LocalArtifactStore
from registry.contexts.flows import AdaptOutcome, AdaptRequest, readapt_plan
from registry.db import Database
from registry.errors import InvalidError
from registry.models.entities import ModelVersion
from registry.services import AdaptationInputs, NewTrial, Registry, SupportTrial
from registry.trials.service import list_support_trials, store_support_trial

from .factories import RIG, add_context, make_version, register_bundle, write_bundle

TOOL4 = {"instrument": "Tool_4_Maryland", "condition": "Pitch_2"}


@pytest.fixture
def rig(db: Database, store: LocalArtifactStore, tmp_path: Path) -> ModelVersion:
    return register_bundle(db, store, write_bundle(tmp_path / "rig", schema=RIG))


def _inputs(version: ModelVersion) -> object:
    def build(stored: Sequence[SupportTrial]) -> AdaptationInputs:
        return AdaptationInputs(model=version.ref, k=len(stored),
                                trials=tuple(t.digest for t in stored))
    return build


def _trials(n: int = 2) -> list[NewTrial]:
    return [NewTrial(data=f"t,jaw_angle\n0,{i}\n".encode(), filename=f"t{i}.csv", n_rows=1)
            for i in range(n)]


def test_a_job_adapts_the_context_its_labels_name(db: Database, store: LocalArtifactStore,
                                                  rig: ModelVersion) -> None:
    registry = Registry(db, store)
    job = registry.enqueue_adaptation(
        model_version_id=rig.id, labels={"condition": "Pitch_2", "instrument": "Tool_4_Maryland"},
        trials=_trials(), created_by="ann", max_attempts=2,
        inputs=_inputs(rig))  # type: ignore[arg-type]
    assert job.labels == TOOL4
    assert job.context_key == "instrument=Tool_4_Maryland,condition=Pitch_2"
    assert (job.surface, job.tool) == (None, None)
    stored = registry.list_support_trials(labels=TOOL4)
    assert len(stored) == 2
    assert all(t.context_key == job.context_key for t in stored)
    assert [j.id for j in registry.list_jobs(labels={"instrument": "Tool_4_Maryland"})] == [
        job.id]
    assert registry.list_jobs(labels={"instrument": "Tool_1"}) == []
    assert [j.id for j in registry.list_jobs(model_version_id=rig.id)] == [job.id]
    assert registry.claim_next_job(worker="w1") is not None
    done, ctx = registry.finish_adaptation(job_id=job.id, created_by="w1",
                                           outcome=AdaptOutcome(z=(0.5,) * rig.d_z))
    assert done.state == "succeeded"
    assert ctx is not None
    assert ctx.labels == TOOL4
    assert registry.get_context(model_version_id=rig.id, labels=TOOL4) == ctx
    assert list(registry.latest_decisions_by_key(rig.id)) == [job.context_key]
    assert list(registry.latest_decisions(rig.id)) == [("Tool_4_Maryland", "Pitch_2")]


@pytest.mark.parametrize(("labels", "field"), [
    ({"instrument": "Tool_4_Maryland"}, "condition"),
    ({**TOOL4, "surface": "steel"}, "surface"),
])
def test_a_job_with_wrong_labels_stores_nothing(db: Database, store: LocalArtifactStore,
                                                rig: ModelVersion, labels: dict[str, str],
                                                field: str) -> None:
    registry = Registry(db, store)
    with pytest.raises(InvalidError, match=field) as err:
        registry.enqueue_adaptation(model_version_id=rig.id, labels=labels, trials=_trials(),
                                    created_by="ann", max_attempts=2,
                                    inputs=_inputs(rig))  # type: ignore[arg-type]
    assert err.value.details["field"] == field
    with pytest.raises(InvalidError, match="surface"):
        registry.enqueue_adaptation(model_version_id=rig.id, surface="steel", tool="soft",
                                    trials=_trials(), created_by="ann", max_attempts=2,
                                    inputs=_inputs(rig))  # type: ignore[arg-type]
    assert registry.list_support_trials() == []
    assert registry.list_jobs() == []


def test_support_trial_labels_are_checked_for_syntax(db: Database,
                                                     store: LocalArtifactStore) -> None:
    with db.write() as s:
        trial = store_support_trial(session=s, store=store, data=b"x", filename="a.csv",
                                    labels={"instrument": "Tool_4", "jaw": "L"},
                                    uploaded_by="ann")
        assert trial.context_key == "instrument=Tool_4,jaw=L"
        swab = store_support_trial(session=s, store=store, data=b"y", filename="b.csv",
                                   surface="steel", tool="soft", uploaded_by="ann")
        assert swab.labels == {"surface": "steel", "tool": "soft"}
        for labels in [{"Jaw": "L"}, {"id": "1"}, {"jaw": "L R"}, {}]:
            with pytest.raises(InvalidError):
                store_support_trial(session=s, store=store, data=b"z", filename="c.csv",
                                    labels=labels, uploaded_by="ann")
        with pytest.raises(InvalidError, match="not both"):
            store_support_trial(session=s, store=store, data=b"z", filename="c.csv",
                                labels={"jaw": "L"}, surface="steel", tool="soft",
                                uploaded_by="ann")
        assert [t.digest for t in list_support_trials(session=s, labels={"jaw": "L"})] == [
            trial.digest]
        assert [t.digest for t in list_support_trials(session=s, tool="soft")] == [
            swab.digest]
        with pytest.raises(InvalidError, match="not both"):
            list_support_trials(session=s, labels={"jaw": "L"}, surface="steel")


def _fake_adapt(request: AdaptRequest) -> AdaptOutcome:
    assert request.labels
    return AdaptOutcome(z=(0.5,) * request.version.d_z, rmse_before=3.0, rmse_after=1.0)


def test_readapt_carries_labels_onto_a_version_of_the_same_schema(
        db: Database, store: LocalArtifactStore, rig: ModelVersion, tmp_path: Path) -> None:
    new = register_bundle(db, store, write_bundle(tmp_path / "rig2", schema=RIG, seed="b",
                                                  d_z=2))
    swab = make_version(db, store)
    with db.write() as s:
        digest = store_support_trial(session=s, store=store, data=b"trial", filename="t.csv",
                                     labels=TOOL4, uploaded_by="ann").digest
    add_context(db, rig, TOOL4, support_digests=(digest,))
    add_context(db, rig, {"instrument": "Tool_1", "condition": "Baseline"},
                support_digests=(digest,))
    plan = readapt_plan(db=db, model_version_id=rig.id, labels={"condition": "Pitch_2"})
    assert [(i.labels, i.ready) for i in plan] == [(TOOL4, True)]
    results = Registry(db, store).readapt(source_version_id=rig.id, target_version_id=new.id,
                                          adapter=_fake_adapt, created_by="ann")
    assert [(r.context_key, r.status) for r in results] == [
        ("instrument=Tool_1,condition=Baseline", "rebuilt"),
        ("instrument=Tool_4_Maryland,condition=Pitch_2", "rebuilt")]
    assert results[1].context is not None
    assert results[1].context.labels == TOOL4
    # Onto a swab version the rig's labels are undeclared: each context fails, saying why.
    onto_swab = Registry(db, store).readapt(source_version_id=rig.id, target_version_id=swab.id,
                                            adapter=_fake_adapt, created_by="ann",
                                            labels=TOOL4)
    assert [r.status for r in onto_swab] == ["failed"]
    assert "instrument" in onto_swab[0].reason
