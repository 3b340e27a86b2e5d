"""An upload's walk from its stored trials to its stored context runs inside the registry."""

from __future__ import annotations

import sys
from pathlib import Path

from app.jobs.flows import Upload, submit_adaptation
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.services import Registry
from runtime.onnx_runtime import Runtime
from tests.app.builders import SURFACE, TOOL, trial, trial_bytes
from tests.app.conftest import make_settings, register_tiny


def test_a_job_runs_to_its_context_with_only_a_runtime_lent(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    settings = make_settings(tmp_path, database)
    store = LocalArtifactStore(settings.registry.artifacts_dir)
    register_tiny(database, store, backbone_dir)
    registry = Registry(database, store)
    queued = submit_adaptation(
        registry=registry, model="tiny@1", surface=SURFACE, tool=TOOL, mode="z",
        uploads=[Upload(f"s{i}.parquet", trial_bytes(trial(30 + i))) for i in range(3)],
        created_by="tests", max_rows=10_000, max_attempts=1, gate=False)
    job = registry.claim_next_job(worker="w")
    assert job is not None
    assert job.id == queued.id

    lent: list[str] = []
    frames: list[str] = []

    def runtime_of(version):  # type: ignore[no-untyped-def]
        lent.append(version.ref)
        return Runtime(backbone_dir)

    def watch(frame, event, arg):  # type: ignore[no-untyped-def]
        if event == "call":
            frames.append(frame.f_code.co_filename)

    sys.setprofile(watch)
    try:
        done = registry.run_adaptation(job=job, worker="w", runtime_of=runtime_of)
    finally:
        sys.setprofile(None)
    assert done.state == "succeeded", done.error
    assert lent == ["tiny@1"]  # the one thing the app lends
    ctx = registry.get_context(model_version_id=job.model_version_id, labels=job.labels)
    assert ctx.current.job_id == job.id
    assert ctx.current.support_digests == job.adaptation.trials
    app_dir = str(Path(__file__).resolve().parents[2] / "app") + "/"
    here = str(Path(__file__).resolve())
    assert [f for f in frames if f.startswith(app_dir)] == []  # never back into app/
    assert here in frames  # (the watch saw the lent callback itself)
