"""The FiLM backbone trains with the shared window recipe, within a wall-clock budget."""

from __future__ import annotations

from pathlib import Path

import pytest

from training.data import load_splits
from training.film_train import FiLMTrainConfig, pretrain_film
from training.models.lstm import TokenBatchNorm

SMALL = {"T": 30, "labels_per_window": 20, "window_batch": 32, "windows_per_epoch": 256,
         "max_epochs": 2, "patience": 2}


def test_film_backbone_uses_the_window_recipe_and_stops_on_the_inner_split(
        tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    _, hist = pretrain_film(splits, FiLMTrainConfig(**SMALL))
    assert [h["epoch"] for h in hist] == [1, 2]
    assert all(h["val_rmse_adc"] < 5 * splits.norm.y_std for h in hist)
    first = FiLMTrainConfig()
    assert first.formulation == "windows"
    assert first.lr == 1e-3  # the trainer's recipe, not a FiLM-specific learning rate


def test_budget_is_checked_after_every_batch(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    cfg = FiLMTrainConfig(**{**SMALL, "windows_per_epoch": None, "max_epochs": 50,
                             "patience": 50, "max_minutes": 0.01})
    _, hist = pretrain_film(splits, cfg)
    assert len(hist) == 1  # the 0.6 s budget ends the first (long) epoch early
    assert hist[-1]["seconds"] < 0.6 + 10.0  # + one validation pass


def test_batchnorm_head_is_a_choice(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    model, _ = pretrain_film(splits, FiLMTrainConfig(**{**SMALL, "max_epochs": 1},
                                                     head_norm="batch"))
    assert isinstance(model.backbone.readout[1], TokenBatchNorm)
    with pytest.raises(ValueError, match="head_norm 'group'"):
        pretrain_film(splits, FiLMTrainConfig(**SMALL, head_norm="group"))
