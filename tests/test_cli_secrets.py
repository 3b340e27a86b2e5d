"""No `--help` page prints a secret taken from the environment (an API key as a default)."""

from __future__ import annotations

from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from app.cli import build

SECRET = "tfk_0123abcd_NEVER-PRINT-THIS-SECRET"


def _paths(group: Any, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    # Typer vendors its own click, so groups are recognised by their `commands`.
    out = [prefix]
    for name, cmd in getattr(group, "commands", {}).items():
        out += _paths(cmd, (*prefix, name))
    return out


def test_no_help_page_shows_the_api_key(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TIPFORCE_API_KEY", SECRET)
    app = build()
    paths = _paths(typer.main.get_command(app))
    assert len(paths) > 10  # the walk reached the subcommands
    runner = CliRunner()
    for path in paths:
        out = runner.invoke(app, [*path, "--help"], env={"TIPFORCE_API_KEY": SECRET,
                                                          "COLUMNS": "200"})
        assert out.exit_code == 0, (path, out.output)
        assert "NEVER-PRINT" not in out.output, f"tipforce {' '.join(path)} --help shows the key"
