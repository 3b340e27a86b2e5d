"""`tipforce models|contexts|db|keys` against a real database, people and --json output."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from registry.cli import register
from registry.db import Database

from .factories import metadata, onnx_bytes


@pytest.fixture
def cli(db: Database, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> typer.Typer:
    url = db.engine.url.render_as_string(hide_password=False)
    if db.engine.dialect.name == "postgresql":
        with db.engine.connect() as conn:
            schema = conn.exec_driver_sql("SELECT current_schema()").scalar_one()
        url += f"?options=-csearch_path%3D{schema}"
    monkeypatch.setenv("TIPFORCE_DATABASE_URL", url)
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(tmp_path / "data"))
    return registry_cli(monkeypatch)


def registry_cli(monkeypatch: pytest.MonkeyPatch) -> typer.Typer:
    """Return the registry's CLI alone under a root command.

    Its root lends no adapter (app/cli.py's lends the project's), so `readapt` without
    --adapt is refused.
    """
    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """Root."""

    register(app)
    return app


def run(app: typer.Typer, *args: str, ok: bool = True) -> str:
    result = CliRunner().invoke(app, list(args))
    if ok:
        assert result.exit_code == 0, (result.output, result.exception)
    else:
        assert result.exit_code == 1, result.output
    return result.output if ok else result.stderr


def test_register_alias_and_inspect(cli: typer.Typer, tmp_path: Path) -> None:
    onnx, meta = tmp_path / "model.onnx", tmp_path / "meta.json"
    onnx.write_bytes(onnx_bytes())
    meta.write_text(metadata().model_dump_json())
    out = run(cli, "models", "register", "tf", "--onnx", str(onnx), "--meta", str(meta),
              "--alias", "staging", "--by", "ann", "--json")
    assert json.loads(out)["version"] == 1
    run(cli, "models", "register", "tf", "--onnx", str(onnx), "--meta", str(meta))
    run(cli, "models", "alias", "tf", "production", "2", "--by", "bob", "--note", "go")
    run(cli, "models", "alias", "tf", "production", "1")
    assert "rollback" in run(cli, "models", "alias", "tf", "production", "--rollback")
    shown = json.loads(run(cli, "models", "show", "tf@production", "--json"))
    assert shown["version"] == 2
    assert shown["aliases"] == ["production"]
    history = json.loads(run(cli, "models", "history", "tf", "--alias", "production", "--json"))
    assert [(e["from_version"], e["to_version"]) for e in history] == [(None, 2), (2, 1), (1, 2)]
    listed = json.loads(run(cli, "models", "list", "--json"))
    assert listed[0]["aliases"] == {"production": 2, "staging": 1}
    assert "tf" in run(cli, "models", "list")
    assert "production" in run(cli, "models", "history", "tf")
    assert "artifact model" in run(cli, "models", "show", "tf@1")
    assert "[not_found]" in run(cli, "models", "show", "tf@9", ok=False)
    assert "archived" in run(cli, "models", "status", "tf", "1", "archived")
    assert "[invalid]" in run(cli, "models", "status", "tf", "1", "gone", ok=False)


def test_contexts_export_import_and_keys(cli: typer.Typer, db: Database, tmp_path: Path) -> None:
    from registry.artifacts import LocalArtifactStore

    from .factories import make_context, make_version

    store = LocalArtifactStore(tmp_path / "data" / "artifacts")
    v = make_version(db, store, "tf")
    ctx = make_context(db, v, z=(1.0, 2.0, 3.0, 4.0))
    assert "steel" in run(cli, "contexts", "list", "--model", "tf@1")
    assert json.loads(run(cli, "contexts", "show", str(ctx.id), "--json"))["current"]["z"] == [
        1.0, 2.0, 3.0, 4.0]
    export = tmp_path / "ctx.json"
    run(cli, "contexts", "export", "--model", "tf", "-o", str(export))
    imported = json.loads(run(cli, "contexts", "import", str(export), "--json"))
    assert imported[0]["current_revision"] == 2
    revs = json.loads(run(cli, "contexts", "history", str(ctx.id), "--json"))
    assert [r["source"] for r in revs] == ["adapted", "imported"]
    reverted = json.loads(run(cli, "contexts", "revert", str(ctx.id), "1", "--json"))
    assert reverted["current_revision"] == 3
    run(cli, "contexts", "retire", str(ctx.id))
    assert run(cli, "contexts", "list", "--json").strip() == "[]"

    created = json.loads(run(cli, "keys", "create", "--name", "ci", "--scope", "write",
                             "--json"))
    assert created["token"].startswith("tfk_")
    assert created["key"]["id"] in run(cli, "keys", "list")
    run(cli, "keys", "revoke", created["key"]["id"])
    assert json.loads(run(cli, "keys", "list", "--json"))[0]["revoked_at"] is not None


def test_db_commands(cli: typer.Typer) -> None:
    out = run(cli, "db", "current")
    assert "up to date" in out
    run(cli, "db", "downgrade", "base")
    assert "[conflict]" in run(cli, "models", "list", ok=False)  # not migrated: told what to do
    assert "needs `tipforce db upgrade`" in run(cli, "db", "current")
    run(cli, "db", "upgrade")
    assert "up to date" in run(cli, "db", "current")


def test_readapt_plan_and_run(cli: typer.Typer, db: Database, tmp_path: Path) -> None:
    from registry.artifacts import LocalArtifactStore
    from registry.trials.service import store_support_trial

    from .factories import make_context, make_version

    store = LocalArtifactStore(tmp_path / "data" / "artifacts")
    old = make_version(db, store, "tf")
    make_version(db, store, "tf", scale=2.0, d_z=3)
    with db.write() as s:
        digest = store_support_trial(session=s, store=store, data=b"trial", filename="t.csv",
                                     surface="steel", tool="soft", uploaded_by="ann").digest
    make_context(db, old, support_digests=(digest,))
    plan = json.loads(run(cli, "contexts", "readapt", "--from", "tf@1", "--to", "tf@2",
                          "--dry-run", "--json"))
    assert [(p["surface"], len(p["trials"])) for p in plan] == [("steel", 1)]
    assert "[invalid]" in run(cli, "contexts", "readapt", "--from", "tf@1", "--to", "tf@2",
                              ok=False)
    done = json.loads(run(cli, "contexts", "readapt", "--from", "tf@1", "--to", "tf@2",
                          "--adapt", "tests.registry.workers:fake_adapt", "--json"))
    assert [(r["status"], r["context"]["current"]["z"]) for r in done] == [
        ("rebuilt", [0.5, 0.5, 0.5])]


def test_a_new_embedded_database_is_created_on_first_use(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    # The README's own-robot path registers straight after `tipforce export`: a database
    # file that does not exist yet is made at the latest revision, not refused.
    monkeypatch.delenv("TIPFORCE_DATABASE_URL", raising=False)
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(tmp_path / "fresh"))
    app = registry_cli(monkeypatch)
    result = CliRunner().invoke(app, ["models", "list", "--json"])
    assert result.exit_code == 0, result.output
    assert "created the database" in result.stderr
    assert json.loads(result.stdout) == []
    assert "up to date" in run(app, "db", "current")


def test_a_tag_command_needs_a_value_or_delete_but_not_both(cli: typer.Typer) -> None:
    for args in (("models", "tag", "tf", "1", "ticket"),
                 ("contexts", "tag", "1", "ticket", "T-1", "--delete")):
        assert "give a VALUE, or --delete without one" in run(cli, *args, ok=False)
