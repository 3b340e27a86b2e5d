"""One optimiser step in one loop; lstm_film an architecture; older FiLM checkpoints still load."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.training.film_fixtures import random_film_model, random_norm
from training.checkpoint import load_checkpoint
from training.film_train import film_recipe, load_film_checkpoint, save_film_checkpoint
from training.models import ARCHITECTURES, TABLE1, build_model
from training.models.lstm_film import LSTMFiLMConfig
from training.trainer import TrainConfig, train

ROOT = Path(__file__).resolve().parents[2]


def _optimiser_steps() -> list[str]:
    """Return `file:function` of every `<optimiser>.step()` call in training/."""
    found = []
    for path in sorted((ROOT / "training").rglob("*.py")):
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef):
                continue
            for node in ast.walk(fn):
                if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                        and node.func.attr == "step" and not node.args
                        and not (isinstance(node.func.value, ast.Name)
                                 and node.func.value.id.startswith("sched"))):
                    found.append(f"{path.relative_to(ROOT)}:{fn.name}")
    return found


def test_training_has_one_optimiser_step_in_one_loop() -> None:
    assert _optimiser_steps() == ["training/steps.py:fit_epoch"]


def test_lstm_film_is_an_architecture_but_not_a_table_one_row() -> None:
    assert ARCHITECTURES["lstm_film"].mode == "stream"
    assert "lstm_film" not in TABLE1
    assert TABLE1 == ("mlp", "cnn", "tcn", "transformer", "lstm")
    model = build_model("lstm_film", n_features=18, d_z=4)
    assert model.cfg.d_z == 4
    assert model.cfg.d_h == 128  # both LSTM layers' states


def test_graft_is_an_lstm_film_option_and_refused_elsewhere(tiny_bench: Path) -> None:
    from training.data import load_splits

    with pytest.raises(ValueError, match="needs arch lstm_film, not 'lstm'"):
        train(load_splits(tiny_bench), TrainConfig(arch="lstm", init_from="graft"))
    assert film_recipe().init_from == "graft"
    assert film_recipe().arch == "lstm_film"


def _old_film_checkpoint(path: Path) -> torch.nn.Module:
    """Write a FiLM checkpoint as `save_film_checkpoint` did before the one format."""
    model = random_film_model(seed=4)
    torch.save({"state_dict": model.state_dict(), "arch": "lstm_film", "T": 0,
                "code_version": "0.2.0+gold",
                "config": {"lstm": dataclasses.asdict(model.backbone.config),
                           "film": model.config_dict()},
                "train_config": {"d_z": 8, "stage": "graft", "head_norm": "layer", "T": 100},
                "normalisation": random_norm().to_dict(),
                "features": [f"f{i}" for i in range(24)], "data_digest": "d" * 64,
                "history": [{"epoch": 1, "val_mse": 0.5, "val_rmse_adc": 9.0,
                             "seconds": 1.0}]}, path)
    return model


def _same_predictions(a: torch.nn.Module, b: torch.nn.Module) -> None:
    x = torch.as_tensor(np.random.default_rng(2).normal(size=(2, 40, 24)).astype(np.float32))
    with torch.no_grad():
        torch.testing.assert_close(a.forward_seq(x)[0], b.forward_seq(x)[0], rtol=0, atol=0)


def test_an_older_film_checkpoint_still_loads(tmp_path: Path) -> None:
    original = _old_film_checkpoint(tmp_path / "old.pt")
    model, doc = load_film_checkpoint(tmp_path / "old.pt")
    _same_predictions(model, original)
    assert doc["history"][0]["val_rmse_adc"] == 9.0
    assert doc["config"] == dataclasses.asdict(LSTMFiLMConfig())
    ck = load_checkpoint(tmp_path / "old.pt")  # and through the architectures' loader
    assert ck.arch == "lstm_film"
    _same_predictions(ck.model, original)


def test_a_film_checkpoint_is_the_one_format_and_round_trips(tmp_path: Path) -> None:
    from types import SimpleNamespace

    model = random_film_model(seed=5)
    splits = SimpleNamespace(norm=random_norm(), features=[f"f{i}" for i in range(24)],
                             digest="e" * 64)
    path = save_film_checkpoint(tmp_path / "new.pt", model, splits,  # type: ignore[arg-type]
                                film_recipe(seed=2), {"history": []})
    ck = load_checkpoint(path)
    assert ck.arch == "lstm_film"
    assert ck.config == LSTMFiLMConfig()
    assert ck.extra["train_config"]["init_from"] == "graft"
    assert ck.extra["train_config"]["seed"] == 2
    _same_predictions(ck.model, model)
    torch.save({**torch.load(path, weights_only=True), "arch": "lstm", "config": {},
                "state_dict": build_model("lstm").state_dict()}, tmp_path / "lstm.pt")
    with pytest.raises(ValueError, match="expected 'lstm_film'"):
        load_film_checkpoint(tmp_path / "lstm.pt")
