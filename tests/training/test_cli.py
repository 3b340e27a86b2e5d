"""CLI: `tipforce train` writes a loadable checkpoint; a missing dataset says how to make one."""

from __future__ import annotations

from pathlib import Path

import typer
from typer.testing import CliRunner

from training.checkpoint import load_checkpoint
from training.cli import register

WIDE = {"COLUMNS": "400"}  # rich wraps error boxes at the terminal width


def app() -> typer.Typer:
    root = typer.Typer()
    register(root)
    return root


def test_train_writes_a_checkpoint(tiny_bench: Path, tmp_path: Path) -> None:
    out = tmp_path / "lstm.pt"
    result = CliRunner().invoke(app(), ["train", "--data", str(tiny_bench), "--arch", "cnn",
                                        "--out", str(out), "--epochs", "1", "--T", "40"])
    assert result.exit_code == 0, result.output
    ck = load_checkpoint(out)
    assert ck.arch == "cnn"
    assert ck.T == 40
    assert ck.extra["metrics"]["rmse"] > 0


def test_missing_data_explains_how_to_make_it(tmp_path: Path) -> None:
    result = CliRunner().invoke(app(), ["reproduce", "--table", "1", "--data",
                                        str(tmp_path / "none")], env=WIDE)
    assert result.exit_code != 0
    assert "tipforce simulate --out" in result.output


def test_unknown_arch_lists_the_valid_ones(tiny_bench: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(app(), ["train", "--data", str(tiny_bench), "--arch", "gru",
                                        "--out", str(tmp_path / "x.pt")])
    assert result.exit_code != 0
    assert "lstm" in result.output


def test_export_refuses_a_missing_checkpoint(tmp_path: Path) -> None:
    result = CliRunner().invoke(app(), ["export", "--checkpoint", str(tmp_path / "none.pt"),
                                        "--out", str(tmp_path / "art")], env=WIDE)
    assert result.exit_code != 0
    assert "no such file" in result.output


def test_train_film_then_export_gives_the_server_artifacts(tiny_bench: Path,
                                                           tmp_path: Path) -> None:
    from runtime.artifacts import load_spec

    ck = tmp_path / "film.pt"
    result = CliRunner().invoke(app(), ["train", "--data", str(tiny_bench), "--arch",
                                        "lstm_film", "--out", str(ck), "--epochs", "1"], env=WIDE)
    assert result.exit_code == 0, result.output
    assert "tipforce export" in result.output
    result = CliRunner().invoke(app(), ["export", "--checkpoint", str(ck), "--out",
                                        str(tmp_path / "art"), "--window", "32"], env=WIDE)
    assert result.exit_code == 0, result.output
    spec = load_spec(tmp_path / "art")
    assert spec.window == 32
    assert spec.source["encoding"] == "stream"


def test_train_film_refuses_window_only_options(tiny_bench: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(app(), ["train", "--data", str(tiny_bench), "--arch",
                                        "lstm_film", "--out", str(tmp_path / "f.pt"), "--T",
                                        "50"], env=WIDE)
    assert result.exit_code != 0
    assert "--T" in result.output


def test_a_run_budget_in_epochs_does_not_depend_on_the_machine() -> None:
    from training.cli import run_budget
    from training.film_train import film_recipe
    from training.trainer import TrainConfig

    cfg = run_budget(TrainConfig(), None, 12)
    assert (cfg.max_epochs, cfg.max_minutes) == (12, None)
    both = run_budget(film_recipe(), 5.0, 12)
    assert (both.max_epochs, both.max_minutes) == (12, 5.0)
    assert run_budget(TrainConfig(), None, None) == TrainConfig()
