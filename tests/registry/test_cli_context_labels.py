"""`tipforce contexts ... --context LABEL=VALUE`: contexts named and shown by their labels."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from typer.testing import CliRunner

from registry.artifacts import LocalArtifactStore
from registry.db import Database

from . import test_cli
from .factories import RIG, add_context, make_context, make_version, write_bundle

cli = test_cli.cli  # the fixture: the registry's commands on the test's database
run = test_cli.run

TOOL4 = {"instrument": "Tool_4_Maryland", "condition": "Pitch_2"}


def refused(app: typer.Typer, *args: str) -> str:
    """Run a command that must fail as a usage error (exit 2); return what it said."""
    result = CliRunner().invoke(app, list(args))
    assert result.exit_code == 2, (result.output, result.exception)
    return " ".join(result.stderr.split())  # the panel wraps long lines


def wide(app: typer.Typer, *args: str) -> str:
    """Run a command that prints a table, on a terminal wide enough not to wrap it."""
    result = CliRunner().invoke(app, list(args), env={"COLUMNS": "200"})
    assert result.exit_code == 0, (result.output, result.exception)
    return result.output


def _rig(cli: typer.Typer, tmp_path: Path, name: str = "rig", seed: str = "a") -> None:
    root = write_bundle(tmp_path / f"{name}-{seed}", schema=RIG, seed=seed)
    run(cli, "models", "register", name, str(root))


def test_contexts_of_another_schema_by_label(cli: typer.Typer, db: Database,
                                             tmp_path: Path) -> None:
    _rig(cli, tmp_path)
    shown = json.loads(run(cli, "models", "show", "rig@1", "--json"))
    assert shown["signal_schema"]["context_labels"] == ["instrument", "condition"]
    from registry.models.service import resolve_model

    with db.read() as s:
        v = resolve_model(session=s, ref="rig@1")
    ctx = add_context(db, v, TOOL4)
    add_context(db, v, {"instrument": "Tool_1", "condition": "Baseline"})
    table = wide(cli, "contexts", "list", "--model", "rig@1", "--context",
                 "instrument=Tool_4_Maryland")
    assert "instrument" in table
    assert "condition" in table
    assert "Tool_4_Maryland" in table
    assert "Baseline" not in table
    listed = json.loads(run(cli, "contexts", "list", "--context", "condition=Pitch_2",
                            "--context", "instrument=Tool_4_Maryland", "--json"))
    assert [(c["id"], c["labels"], c["surface"]) for c in listed] == [(ctx.id, TOOL4, None)]
    assert "Tool_4_Maryland" in wide(cli, "contexts", "show", str(ctx.id))
    assert "instrument=Tool_4_Maryland,condition=Pitch_2" in run(cli, "contexts", "retire",
                                                                 str(ctx.id))


def test_bad_labels_exit_2_naming_the_label(cli: typer.Typer, tmp_path: Path) -> None:
    _rig(cli, tmp_path)
    assert "jaw" in refused(cli, "contexts", "list", "--model", "rig", "--context", "jaw=L")
    assert "'bogus' is not LABEL=VALUE" in refused(cli, "contexts", "list", "--context",
                                                   "bogus")
    assert "surface" in refused(cli, "contexts", "export", "--model", "rig", "--surface",
                                "steel")
    assert "instrument" in refused(cli, "contexts", "list", "--context",
                                   "instrument=a,instrument=b")
    assert "Tool 4" in refused(cli, "contexts", "jobs", "--context", "instrument=Tool 4")
    _rig(cli, tmp_path, seed="b")
    assert "jaw" in refused(cli, "contexts", "readapt", "--from", "rig@1", "--to", "rig@2",
                            "--context", "jaw=L", "--dry-run")


def test_export_import_and_readapt_one_context(cli: typer.Typer, db: Database,
                                               tmp_path: Path) -> None:
    from registry.models.service import resolve_model
    from registry.trials.service import store_support_trial

    _rig(cli, tmp_path)
    _rig(cli, tmp_path, seed="b")
    store = LocalArtifactStore(tmp_path / "data" / "artifacts")
    with db.write() as s:
        v = resolve_model(session=s, ref="rig@1")
        digest = store_support_trial(session=s, store=store, data=b"trial", filename="t.csv",
                                     labels=TOOL4, uploaded_by="ann").digest
    add_context(db, v, TOOL4, support_digests=(digest,))
    add_context(db, v, {"instrument": "Tool_1", "condition": "Baseline"},
                support_digests=(digest,))
    export = tmp_path / "ctx.json"
    run(cli, "contexts", "export", "--model", "rig@1", "-o", str(export),
        "--context", "instrument=Tool_4_Maryland,condition=Pitch_2")
    assert [c["labels"] for c in json.loads(export.read_text())["contexts"]] == [TOOL4]
    imported = json.loads(run(cli, "contexts", "import", str(export), "--json"))
    assert [(c["labels"], c["current_revision"]) for c in imported] == [(TOOL4, 2)]
    plan = json.loads(run(cli, "contexts", "readapt", "--from", "rig@1", "--to", "rig@2",
                          "--context", "condition=Baseline", "--dry-run", "--json"))
    assert [p["context_key"] for p in plan] == ["instrument=Tool_1,condition=Baseline"]
    done = json.loads(run(cli, "contexts", "readapt", "--from", "rig@1", "--to", "rig@2",
                          "--context", "condition=Pitch_2", "--adapt",
                          "tests.registry.workers:fake_adapt", "--json"))
    assert [(r["labels"], r["status"]) for r in done] == [(TOOL4, "rebuilt")]
    plan_table = wide(cli, "contexts", "readapt", "--from", "rig@1", "--to", "rig@2",
                      "--dry-run")
    assert "Tool_4_Maryland" in plan_table
    assert "Baseline" in plan_table


def test_swab_contexts_by_surface_and_tool_or_context(cli: typer.Typer, db: Database,
                                                     tmp_path: Path) -> None:
    store = LocalArtifactStore(tmp_path / "data" / "artifacts")
    v = make_version(db, store, "tf")
    steel = make_context(db, v, "steel", "soft")
    make_context(db, v, "wood", "hard")
    by_surface = json.loads(run(cli, "contexts", "list", "--surface", "steel", "--json"))
    by_context = json.loads(run(cli, "contexts", "list", "--context", "surface=steel",
                                "--model", "tf", "--json"))
    assert [c["id"] for c in by_surface] == [c["id"] for c in by_context] == [steel.id]
    table = wide(cli, "contexts", "list", "--tool", "soft")
    assert "surface" in table
    assert "steel" in table
    assert "wood" not in table
    assert "(steel, soft)" in run(cli, "contexts", "retire", str(steel.id))
