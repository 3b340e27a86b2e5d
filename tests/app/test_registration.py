"""One registration for the CLI, the upload route and the demo; caches dropped after commit.

A version registered with ``tipforce models register NAME EXPORT_DIR`` must serve like an
uploaded one: the test starts the app on the same database and data directory, registers
through the CLI (CliRunner), then infers over HTTP.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from app.background import running
from app.main import create_app
from registry.cli import register as register_cli
from registry.db import Database
from registry.services import Bundle, LocalArtifactStore, Registry
from runtime.artifacts import SPEC_FILE
from tests.app.conftest import BACKENDS, make_settings
from tests.app.test_oip import infer_body, windows
from tests.app.test_resources import bundle_files


def _cli(db: Database, data_dir: Path, monkeypatch: pytest.MonkeyPatch) -> typer.Typer:
    url = db.engine.url.render_as_string(hide_password=False)
    if db.engine.dialect.name == "postgresql":
        with db.engine.connect() as conn:
            schema = conn.exec_driver_sql("SELECT current_schema()").scalar_one()
        url += f"?options=-csearch_path%3D{schema}"
    monkeypatch.setenv("TIPFORCE_DATABASE_URL", url)
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(data_dir))
    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """Root."""

    register_cli(app)
    return app


def _invoke(app: typer.Typer, *args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


@pytest.fixture
def served(database: Database, tmp_path: Path,
           monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[typer.Typer, httpx.Client, str]]:
    """Yield the registry CLI and a client of an app on the same database and data dir."""
    settings = make_settings(tmp_path, database)
    cli = _cli(database, settings.data_dir, monkeypatch)
    _, token = Registry(database, LocalArtifactStore(settings.registry.artifacts_dir)
                        ).create_api_key(name="admin", scopes=["admin"], created_by="tests")
    app = create_app(settings, db=database)
    with running(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        yield cli, client, token


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_a_version_registered_from_the_cli_serves(
        served: tuple[typer.Typer, httpx.Client, str], backbone_dir: Path) -> None:
    cli, client, _ = served
    code, out = _invoke(cli, "models", "register", "clitiny", str(backbone_dir), "--alias",
                        "production", "--description", "from the CLI", "--by", "ann",
                        "--json")
    assert code == 0, out
    registered = json.loads(out)
    assert (registered["version"], registered["aliases"]) == (1, ["production"])
    assert {a["role"] for a in registered["artifacts"]} >= {"model", "spec", "film_head"}
    assert client.get("/v2/models/clitiny/ready").json() == {"name": "clitiny", "ready": True}
    x = windows(3)
    r = client.post("/v2/models/clitiny/versions/production/infer", json=infer_body(x))
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["model_version"] == "1"
    force = {o["name"]: o["data"] for o in body["outputs"]}
    assert len(force["force_adc"]) == 3
    assert np.isfinite(force["force_n"]).all()
    assert len(set(force["force_adc"])) > 1  # three different windows, three estimates


def test_cli_and_upload_register_the_same_version(
        served: tuple[typer.Typer, httpx.Client, str], backbone_dir: Path,
        tmp_path: Path) -> None:
    cli, client, token = served
    fields = {"data_digest": "1" * 64, "fsr_coeffs": [0.0, 0.01, 0.0],
              "description": "same", "metrics": {"val_rmse_adc": 3.5}}
    meta = tmp_path / "meta.json"
    meta.write_text(json.dumps(fields))
    code, out = _invoke(cli, "models", "register", "cli", str(backbone_dir), "--meta",
                        str(meta), "--json")
    assert code == 0, out
    by_cli = json.loads(out)
    r = client.post("/models/upload/versions", headers={"Authorization": f"Bearer {token}"},
                    files=bundle_files(backbone_dir), data={"metadata": json.dumps(fields)})
    assert r.status_code == 201, r.text
    by_upload = client.get("/models/upload@1").json()
    by_cli_http = client.get("/models/cli@1").json()
    assert by_cli_http["artifacts"] == by_upload["artifacts"]
    assert by_cli["fsr_calibration"]["coeffs"] == [0.0, 0.01, 0.0]
    for key in ("architecture", "window_t", "d_z", "fsr_calibration", "metrics",
                "description", "data_digest"):
        assert by_cli_http[key] == by_upload[key], key


def test_cli_refuses_a_folder_that_is_not_a_complete_export(
        served: tuple[typer.Typer, httpx.Client, str], backbone_dir: Path,
        tmp_path: Path) -> None:
    cli, client, _ = served
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in backbone_dir.iterdir():
        (broken / f.name).write_bytes(f.read_bytes())
    step = broken / "step.onnx"
    step.write_bytes(step.read_bytes()[:-1])
    code, out = _invoke(cli, "models", "register", "bad", str(broken))
    assert code == 1
    assert "[invalid]" in out
    assert "step.onnx" in out
    (broken / SPEC_FILE).unlink()
    code, out = _invoke(cli, "models", "register", "bad", str(broken))
    assert code == 1
    assert SPEC_FILE in out
    code, out = _invoke(cli, "models", "register", "bad")
    assert code == 1
    assert "EXPORT_DIR" in out
    assert client.get("/models").json() == []


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_caches_are_dropped_after_commit_without_the_route(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    # A long TTL: only the commit hook can make the new alias target visible at once.
    settings = make_settings(tmp_path, database, cache_ttl_s=600.0)
    registry = Registry(database, LocalArtifactStore(settings.registry.artifacts_dir))
    registry.register_version(name="tiny", bundle=Bundle.from_dir(backbone_dir),
                              alias="production", created_by="tests")
    _, token = registry.create_api_key(name="admin", scopes=["admin"], created_by="tests")
    app = create_app(settings, db=database)
    admin = {"Authorization": f"Bearer {token}"}
    x = windows(1)
    with running(app) as url, httpx.Client(base_url=url, timeout=60) as c:
        infer = "/v2/models/tiny/versions/production/infer"
        assert c.post(infer, json=infer_body(x)).json()["model_version"] == "1"
        r = c.post("/models/tiny/versions", headers=admin, files=bundle_files(backbone_dir),
                   data={"metadata": json.dumps({"data_digest": "2" * 64})})
        assert r.status_code == 201, r.text
        r = c.put("/models/tiny/aliases/production", headers=admin, json={"version": 2})
        assert r.status_code == 200, r.text
        assert c.post(infer, json=infer_body(x)).json()["model_version"] == "2"
        assert c.delete("/models/tiny/aliases/production", headers=admin).status_code == 200
        assert c.post(infer, json=infer_body(x)).status_code == 404


def test_a_bare_graph_from_the_cli_is_refused_with_how_to_register_it(
        served: tuple[typer.Typer, httpx.Client, str], tmp_path: Path) -> None:
    from tests.registry.factories import metadata, onnx_bytes

    cli, client, _ = served
    onnx, meta = tmp_path / "model.onnx", tmp_path / "meta.json"
    onnx.write_bytes(onnx_bytes())
    meta.write_text(metadata(window_t=64, d_z=8).model_dump_json())
    code, out = _invoke(cli, "models", "register", "bare", "--onnx", str(onnx), "--meta",
                        str(meta))
    assert code == 0, out
    assert "not servable" in out
    assert client.get("/v2/models/bare/ready").json() == {"name": "bare", "ready": False}
    r = client.post("/v2/models/bare/infer", json=infer_body(windows(1)))
    assert r.status_code == 404
    assert "tipforce models register bare DIR" in r.text
