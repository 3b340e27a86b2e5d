"""`tipforce contexts readapt` and `contexts jobs` through the whole CLI, no plugin needed."""

from __future__ import annotations

import json

import pytest
import typer
from typer.testing import CliRunner

from registry.artifacts import LocalArtifactStore
from tests.app.conftest import Env, register_tiny, wait_for_job
from tests.app.test_adaptations import upload
from tests.app.test_gate_api import OFFSET_ADC, files


@pytest.fixture
def cli(env: Env, backbone_dir: object, monkeypatch: pytest.MonkeyPatch) -> typer.Typer:
    """The root `tipforce` command on the test's bank, as the console script builds it."""
    from app import cli as root
    monkeypatch.setenv("TIPFORCE_DATABASE_URL", env.settings.database_url)
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(env.settings.data_dir))
    return root.build()


def run(cli: typer.Typer, *args: str) -> str:
    result = CliRunner().invoke(cli, list(args))
    assert result.exit_code == 0, (result.output, result.exception)
    return result.output


def test_readapt_uses_the_projects_gated_adapter(env: Env, cli: typer.Typer,
                                                  backbone_dir: object) -> None:
    # A context of tiny@1 whose regime needs its own readout (a large FSR offset), so the
    # gate accepts its rebuild on tiny@2 whatever the tiny backbone learnt.
    job = wait_for_job(env.client, upload(env, files(range(10, 14), OFFSET_ADC),
                                          mode="z+readout").json()["id"])
    assert job["state"] == "succeeded", job
    # tiny@2 as staging: production cannot move to a version without tiny@1's contexts.
    register_tiny(env.db, LocalArtifactStore(env.settings.registry.artifacts_dir),
                  backbone_dir, alias="staging")  # type: ignore[arg-type]
    done = json.loads(run(cli, "contexts", "readapt", "--from", "tiny@1", "--to", "tiny@2",
                          "--json"))
    assert [r["status"] for r in done] == ["rebuilt"], done
    rev = done[0]["context"]["current"]
    assert rev["validation"]["z0"] > rev["validation"]["z+readout"]
    assert done[0]["context"]["model_name"] == "tiny"
    assert done[0]["context"]["model_version"] == 2


def test_jobs_lists_the_decision_and_why(env: Env, cli: typer.Typer) -> None:
    env.settings.adapt_margin = 0.99
    job = wait_for_job(env.client, upload(env, files(range(10, 13))).json()["id"])
    assert job["state"] == "rejected"
    listed = json.loads(run(cli, "contexts", "jobs", "--state", "rejected", "--json"))
    assert [j["id"] for j in listed] == [job["id"]]
    assert listed[0]["result"]["decision"] == "rejected"
    table = run(cli, "contexts", "jobs")
    assert "rejected" in table
    assert "needs" in table  # the reason, with the figures
