"""Every help page and every table of the command line at COLUMNS=80 (issue 31).

Help: each page renders, no line is wider than 80 and the option help starts within the
first 40 columns, so it has room. Tables: on a registry with every kind of row (a swab and
a rig version, tags, alias moves, contexts with gate figures, a rejected job with a long
reason, keys), no line is wider than 80, no cell is cut short and the long reason is
printed whole.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from app.cli import build

WIDTH = 80
ENV = {"COLUMNS": str(WIDTH), "TERM": "dumb"}
REASON = ("cross-validated RMSE 24.51 ADC (z) vs z₀ 23.60 (needs ≤ 22.89); 24.51 vs the "
          "current revision 22.10 on the 2 trial(s) it was not fitted on (needs ≤ 21.44); "
          "margin 3%")


def _root() -> typer.Typer:
    return build()


def _commands(group: Any, path: list[str]) -> Iterator[list[str]]:
    yield path
    for name, sub in getattr(group, "commands", {}).items():
        yield from _commands(sub, [*path, name])


def _pages() -> list[list[str]]:
    return list(_commands(typer.main.get_command(_root()), []))


@pytest.mark.parametrize("path", _pages(), ids=lambda p: " ".join(p) or "tipforce")
def test_every_help_page_fits_80_columns(path: list[str]) -> None:
    result = CliRunner().invoke(_root(), [*path, "--help"], env=ENV)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert max(len(line) for line in lines) <= WIDTH, result.output
    # Option help: click's two columns; the text starts by column 40 (room to read).
    starts = [m.start(2) for line in lines
              if (m := re.match(r"^\s+(-\S.*?\S)\s{2,}(\S)", line))]
    assert not starts or max(starts) <= 40, result.output


@pytest.fixture
def registry_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """A migrated SQLite registry with every kind of row the tables show."""
    from registry import migrate
    from registry.artifacts import LocalArtifactStore
    from registry.config import sqlite_url
    from registry.contexts.flows import AdaptOutcome
    from registry.db import Database, make_engine
    from registry.keys.service import create_api_key
    from registry.services import AdaptationInputs, NewTrial, Registry
    from tests.registry.factories import RIG, add_context, register_bundle, write_bundle

    url = sqlite_url(tmp_path / "tipforce.db")
    engine = make_engine(url)
    migrate.upgrade(engine)
    db = Database(engine)
    store = LocalArtifactStore(tmp_path / "data" / "artifacts")
    reg = Registry(db, store)
    swab = register_bundle(db, store, write_bundle(tmp_path / "swab"), name="tipforce-lstm")
    register_bundle(db, store, write_bundle(tmp_path / "swab2", seed="b"), name="tipforce-lstm")
    rig = register_bundle(db, store, write_bundle(tmp_path / "rig", schema=RIG), name="rig")
    reg.set_alias(name="tipforce-lstm", alias="production", version=1, moved_by="ann",
                  note="first validated backbone of the lab")
    reg.set_alias(name="tipforce-lstm", alias="staging", version=2, moved_by="bob")
    reg.set_version_tag(name="tipforce-lstm", version=1, key="validated_by",
                        value="ann, on the lab-3 recordings of 2027-01", set_by="ann")
    validation = {"z0": 61.23, "current": None, "z": 18.41, "z+readout": 17.92, "folds": 5,
                  "margin": 0.03}
    for surface, tool in (("steel", "soft"), ("composite", "hard"), ("wood", "soft")):
        add_context(db, swab, {"surface": surface, "tool": tool}, rmse_before=61.234567,
                    rmse_after=18.412345, validation=validation)
    ctx = add_context(db, rig, {"instrument": "Tool_4_Maryland", "condition": "Pitch_2"},
                      rmse_before=12.3456789, rmse_after=4.56789)
    reg.set_context_tag(context_id=ctx.id, key="ticket", value="T-7", set_by="ann")
    job = reg.enqueue_adaptation(
        model_version_id=swab.id, labels={"surface": "composite", "tool": "standard"},
        created_by="ann", max_attempts=1,
        inputs=lambda trials: AdaptationInputs(model=swab.ref, mode="z", k=len(trials),
                                               trials=tuple(t.digest for t in trials)),
        trials=[NewTrial(data=b"t,fsr\n0,1\n", filename="a.csv", n_rows=1, meta={})])
    reg.claim_next_job(worker="w")
    reg.finish_adaptation(job_id=job.id, created_by="ann", outcome=AdaptOutcome(
        z=(0.0,) * 4, rmse_before=23.6, rmse_after=22.5, decision="rejected", reason=REASON,
        mode="z", validation={**validation, "z0": 23.6, "z": 24.51}))
    with db.write() as session:
        create_api_key(session=session, name="robot-cell-3", scopes=["read"],
                       created_by="ann")
    db.dispose()
    monkeypatch.setenv("TIPFORCE_DATABASE_URL", url)
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(tmp_path / "data"))
    return {"ctx": str(ctx.id)}


TABLES = [
    ["models", "list"], ["models", "list", "tipforce-lstm"], ["models", "show", "tipforce-lstm"],
    ["models", "show", "rig@1"], ["models", "history", "tipforce-lstm"],
    ["models", "tag", "tipforce-lstm", "2", "dataset", "lab-3"],
    ["contexts", "list"], ["contexts", "list", "--model", "rig@1"], ["contexts", "show", "1"],
    ["contexts", "history", "1"], ["contexts", "jobs"], ["contexts", "tag", "{ctx}", "k", "v"],
    ["contexts", "readapt", "--from", "tipforce-lstm@1", "--to", "tipforce-lstm@2",
     "--dry-run"],
    ["keys", "list"],
]


@pytest.mark.parametrize("args", TABLES, ids=lambda a: " ".join(a[:2]))
def test_every_table_fits_80_columns(registry_env: dict[str, str], args: list[str]) -> None:
    args = [a.format(**registry_env) for a in args]
    result = CliRunner().invoke(_root(), args, env=ENV)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert max(len(line) for line in lines) <= WIDTH, result.output
    shown = result.output.replace("…]", "").replace(", …", "")  # z: "[0.1, …] (8)"
    assert "…" not in shown, result.output  # no cell cut short
    if args[:2] == ["contexts", "jobs"]:
        assert " ".join(REASON.split()) in " ".join(result.output.split())
    if args[:2] == ["contexts", "list"]:
        assert "61.234567" not in result.output  # figures rounded
