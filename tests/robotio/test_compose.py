"""compose.yaml, checked against the code (there is no Docker engine to run it here).

Correct by construction: every TIPFORCE_* variable is a Settings field, every command is a
real `tipforce` command with real options, the start order follows health, the database
URL matches the PostgreSQL service, and the server and workers share one data volume.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import typer.main
import yaml

from app.cli import build
from app.settings import Settings

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    doc: dict[str, Any] = yaml.safe_load((ROOT / "compose.yaml").read_text())
    return doc


def tipforce_services(compose: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {k: v for k, v in compose["services"].items() if k != "postgres"}


def test_services_are_postgres_a_server_and_two_workers(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert set(services) == {"postgres", "server", "worker-1", "worker-2"}
    assert services["postgres"]["image"].startswith("postgres:")
    for name, svc in tipforce_services(compose).items():
        assert svc["build"] == ".", name  # the Dockerfile's image
        assert svc["image"] == "tipforce:latest", name
    assert (ROOT / "Dockerfile").exists()
    assert [s["command"][1] for s in tipforce_services(compose).values()] == [
        "serve", "worker", "worker"]


def test_environment_names_are_settings_fields(compose: dict[str, Any]) -> None:
    fields = set(Settings.model_fields)
    prefix = Settings.model_config["env_prefix"]
    for name, svc in tipforce_services(compose).items():
        env = svc["environment"]
        for var in env:
            assert var.startswith(prefix), (name, var)
            assert var.removeprefix(prefix).lower() in fields, (name, var)
        assert env["TIPFORCE_JOBS"] == "procrastinate"


def test_settings_accept_the_environment(compose: dict[str, Any],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    env = compose["services"]["server"]["environment"]
    for var, value in env.items():
        monkeypatch.setenv(var, value.replace("${TIPFORCE_DB_PASSWORD:-tipforce}", "pw"))
    settings = Settings()
    assert settings.jobs == "procrastinate"
    assert settings.database_url == "postgresql+psycopg://tipforce:pw@postgres:5432/tipforce"
    assert str(settings.data_dir) == "/data"


def test_database_url_matches_the_postgres_service(compose: dict[str, Any]) -> None:
    pg = compose["services"]["postgres"]["environment"]
    url = compose["services"]["server"]["environment"]["TIPFORCE_DATABASE_URL"]
    assert url == (f"postgresql://{pg['POSTGRES_USER']}:{pg['POSTGRES_PASSWORD']}"
                   f"@postgres:5432/{pg['POSTGRES_DB']}")
    assert f"-U {pg['POSTGRES_USER']} -d {pg['POSTGRES_DB']}" in " ".join(
        compose["services"]["postgres"]["healthcheck"]["test"])


def test_commands_and_options_exist(compose: dict[str, Any]) -> None:
    root = typer.main.get_command(build())
    for name, svc in tipforce_services(compose).items():
        cmd = svc["command"]
        assert cmd[0] == "tipforce", name
        command = root.commands[cmd[1]]  # type: ignore[attr-defined]
        options = {o for p in command.params for o in p.opts}
        for arg in cmd[2:]:
            if arg.startswith("--"):
                assert arg in options, (name, arg, sorted(options))


def test_start_order_follows_health(compose: dict[str, Any]) -> None:
    services = compose["services"]
    for name, svc in services.items():
        assert svc.get("healthcheck", {}).get("test"), name
        for dep, cond in (svc.get("depends_on") or {}).items():
            assert dep in services, (name, dep)
            assert cond == {"condition": "service_healthy"}, (name, dep)
    assert set(services["server"]["depends_on"]) == {"postgres"}
    assert {"postgres", "server"} <= set(services["worker-1"]["depends_on"])
    assert "worker-1" in services["worker-2"]["depends_on"]
    # The worker checks the table the worker itself creates (procrastinate's).
    assert "procrastinate_jobs" in " ".join(services["worker-1"]["healthcheck"]["test"])


def test_server_and_workers_share_the_data_volume(compose: dict[str, Any]) -> None:
    for name, svc in tipforce_services(compose).items():
        assert svc["volumes"] == ["tipforce-data:/data"], name
        assert svc["environment"]["TIPFORCE_DATA_DIR"] == "/data"
    assert set(compose["volumes"]) == {"postgres-data", "tipforce-data"}
    assert compose["services"]["server"]["ports"] == ["8000:8000", "8001:8001"]
