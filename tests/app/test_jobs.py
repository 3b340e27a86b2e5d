"""Jobs survive restarts; the Python client; procrastinate workers on PostgreSQL."""

from __future__ import annotations

import asyncio
import os
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.background import running
from app.jobs.flows import Upload, submit_adaptation
from app.main import create_app
from app.settings import Settings
from client.http import ApiError, AsyncClient, Client
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.jobs.service import claim_next_job, get_job, recover_stale_jobs
from registry.services import Registry
from tests.app.builders import SURFACE, TOOL, WINDOW_T, trial, trial_bytes
from tests.app.conftest import PG_ENV, Env, make_settings, register_tiny, wait_for_job


@dataclass
class Bank:
    """A registered tiny model and no running server."""

    db: Database
    settings: Settings


@pytest.fixture
def bank(database: Database, tmp_path: Path, backbone_dir: Path) -> Bank:
    settings = make_settings(tmp_path, database)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    return Bank(db=database, settings=settings)


def queue_job(env: Bank, n: int = 2) -> str:
    store = LocalArtifactStore(env.settings.registry.artifacts_dir)
    job = submit_adaptation(
        registry=Registry(env.db, store), model="tiny@1", surface=SURFACE, tool=TOOL, mode="z",
        uploads=[Upload(f"s{i}.parquet", trial_bytes(trial(20 + i))) for i in range(n)],
        created_by="tests", max_rows=10_000, max_attempts=2,
        gate=False)  # these tests are about recovery: the gate is tested in test_gate*.py
    return job.id


def test_a_job_left_running_by_a_dead_server_is_retried_at_start_up(bank: Bank) -> None:
    env = bank
    job_id = queue_job(env)
    # Another "server" claimed it and died: the job is running with nobody working on it.
    with env.db.write() as session:
        claimed = claim_next_job(session=session, worker="dead-server")
    assert claimed is not None
    assert claimed.id == job_id
    with running(create_app(env.settings, db=env.db)) as url, httpx.Client(base_url=url) as c:
        done = wait_for_job(c, job_id)
    assert done["state"] == "succeeded", done
    assert done["attempts"] == 2
    with env.db.read() as session:
        assert get_job(session=session, job_id=job_id).worker != "dead-server"


def test_a_job_out_of_attempts_is_marked_failed_never_left_running(bank: Bank) -> None:
    env = bank
    job_id = queue_job(env)
    for worker in ("dead-1", "dead-2"):  # max_attempts=2: two servers died running it
        with env.db.write() as session:
            claimed = claim_next_job(session=session, worker=worker)
            assert claimed is not None
        if worker == "dead-1":  # the first restart requeued it
            with env.db.write() as session:
                recover_stale_jobs(session=session, stale_after=None)
    # The second dead server used the last attempt: this start-up must fail the job.
    with running(create_app(env.settings, db=env.db)) as url, httpx.Client(base_url=url) as c:
        body = c.get(f"/adaptations/{job_id}").json()
    assert body["state"] == "failed", body
    assert "no attempts left" in body["error"]


def test_sync_and_async_clients(env: Env) -> None:
    token = env.writer["Authorization"].split()[1]
    env.settings.adapt_gate = False  # every fit becomes a revision (see test_adaptations)
    files = [(f"c{i}.parquet", trial_bytes(trial(30 + i))) for i in range(3)]
    x = trial(60).features()[None, :WINDOW_T]
    with Client(env.url, api_key=token) as tf:
        assert tf.ready()
        assert tf.models()[0]["name"] == "tiny"
        job = tf.adapt(files, model="tiny@production", surface=SURFACE, tool=TOOL)
        assert job["state"] == "succeeded"
        force = tf.infer("tiny", x, surface=SURFACE, tool=TOOL)
        assert force.adc.shape == (1,)
        assert force.parameters["context_id"] == job["context_id"]
        assert tf.contexts("tiny@1")[0]["surface"] == SURFACE
        with pytest.raises(ApiError) as info:
            tf.infer("nope", x)
        assert info.value.status == 404
        assert info.value.code == "not_found"

    async def run() -> np.ndarray:
        async with AsyncClient(env.url, api_key=token) as tfa:
            assert await tfa.ready()
            return (await tfa.infer("tiny", x, surface=SURFACE, tool=TOOL)).adc

    np.testing.assert_allclose(asyncio.run(run()), force.adc)


@pytest.mark.postgres
@pytest.mark.parametrize("database", ["postgres"], indirect=True)
def test_procrastinate_worker_runs_jobs_the_server_announced(
        database: object, tmp_path: Path, backbone_dir: Path) -> None:
    from app.jobs.executor import worker_name
    from app.jobs.queue import QUEUE, WorkerContext, apply_schema, make_app, set_context
    from app.serving.models import ModelCache
    from tests.app.conftest import _keys

    if not os.environ.get(PG_ENV):
        pytest.skip(f"{PG_ENV} is not set")
    assert isinstance(database, Database)
    pg_url = database.engine.url.render_as_string(hide_password=False)
    # Gate off: this test is about the queue (the gate is tested in test_gate*.py).
    settings = make_settings(tmp_path, database, jobs="procrastinate", adapt_gate=False)
    store = LocalArtifactStore(settings.registry.artifacts_dir)
    register_tiny(database, store, backbone_dir)
    token = _keys(database)["write"]["Authorization"].split()[1]
    # procrastinate's pool must see the test's schema (and only it).
    pool = {"kwargs": {"options": f"-csearch_path={_search_path(database)}"}}
    queue_app = make_app(pg_url, **pool)
    with queue_app.open():
        apply_schema(queue_app)
    app = create_app(settings, db=database)
    app.state.services.jobs.app = make_app(pg_url, **pool)  # same schema as the test
    with running(app) as url, Client(url, api_key=token) as tf:
        job = tf.submit_adaptation([(f"p{i}.parquet", trial_bytes(trial(40 + i)))
                                    for i in range(2)], model="tiny@1", surface=SURFACE,
                                   tool=TOOL)
        assert tf.job(job["id"])["state"] == "queued"  # no thread in the server runs it
        set_context(WorkerContext(registry=Registry(database, store), name=worker_name("test"),
                                  models=ModelCache(store, settings.model_cache_dir)))
        make_app(pg_url, **pool).run_worker(queues=[QUEUE], wait=False,
                                                 install_signal_handlers=False)
        assert tf.job(job["id"])["state"] == "succeeded"


def _search_path(db: object) -> str:
    from registry.db import Database

    assert isinstance(db, Database)
    with db.engine.connect() as conn:
        return str(conn.exec_driver_sql("SHOW search_path").scalar())


def test_the_worker_sweep_runs_jobs_whose_announcement_was_lost(bank: Bank) -> None:
    from app.jobs.executor import worker_name
    from app.jobs.queue import WorkerContext, run_sweep, set_context
    from app.serving.models import ModelCache

    job_id = queue_job(bank)  # stored, but no procrastinate task was deferred
    store = LocalArtifactStore(bank.settings.registry.artifacts_dir)
    set_context(WorkerContext(registry=Registry(bank.db, store), name=worker_name("sweep"),
                              models=ModelCache(store, bank.settings.model_cache_dir)))
    assert run_sweep() == 1
    with bank.db.read() as session:
        assert get_job(session=session, job_id=job_id).state == "succeeded"
