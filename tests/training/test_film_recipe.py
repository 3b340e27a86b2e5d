"""The FiLM backbone trains by the one loop with the shared window recipe, within a budget."""

from __future__ import annotations

from pathlib import Path

import pytest

from training.data import load_splits
from training.film_train import film_recipe, pretrain_film
from training.models.lstm import TokenBatchNorm

SMALL = {"T": 30, "labels_per_window": 20, "window_batch": 32, "windows_per_epoch": 256,
         "max_epochs": 2, "patience": 2}


def test_film_backbone_uses_the_window_recipe_and_stops_on_the_inner_split(
        tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    _, hist = pretrain_film(splits, film_recipe(**SMALL))
    assert [h["epoch"] for h in hist] == [1, 2]
    assert all(h["val_rmse_adc"] < 5 * splits.norm.y_std for h in hist)
    first = film_recipe()
    assert first.formulation == "windows"
    assert first.lr == 1e-3  # the trainer's recipe, not a FiLM-specific learning rate


def test_budget_is_checked_after_every_batch(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    cfg = film_recipe(**{**SMALL, "windows_per_epoch": None, "max_epochs": 50,
                         "patience": 50, "max_minutes": 0.01})
    _, hist = pretrain_film(splits, cfg)
    assert len(hist) == 1  # the 0.6 s budget ends the first (long) epoch early
    assert hist[-1]["seconds"] < 0.6 + 10.0  # + one validation pass


def test_batchnorm_head_is_a_choice(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    model, _ = pretrain_film(splits, film_recipe(**{**SMALL, "max_epochs": 1},
                                                 model={"head_norm": "batch"}))
    assert isinstance(model.backbone.readout[1], TokenBatchNorm)
    with pytest.raises(ValueError, match="head_norm 'group'"):
        pretrain_film(splits, film_recipe(**SMALL, model={"head_norm": "group"}))


def test_graft_stage_serves_exactly_table_one_lstm_of_the_same_seed(tiny_bench: Path) -> None:
    import numpy as np
    import torch

    from training import formulations as fm
    from training.trainer import TrainConfig, backbone_recipe, train

    # the recipe is Table I's LSTM row's: every setting but the model's name matches
    assert backbone_recipe(film_recipe()) == TrainConfig(arch="lstm")
    assert backbone_recipe(film_recipe(model={"head_norm": "batch", "d_z": 4})) == TrainConfig(
        arch="lstm", model={"head_norm": "batch"})
    splits = load_splits(tiny_bench)
    cfg = film_recipe(**SMALL, seed=3, init_from="graft")
    film, hist = pretrain_film(splits, cfg)
    lstm = train(splits, backbone_recipe(cfg)).model
    assert [h["epoch"] for h in hist] == [1, 2]  # the LSTM's epochs are the history
    served = fm.predict_stream(film, splits.val)
    plain = fm.predict_stream(lstm, splits.val)
    for a, b in zip(served, plain, strict=True):
        np.testing.assert_allclose(a.y_norm, b.y_norm, atol=1e-5)
    # z moves the output away from the LSTM's: the projectors are not degenerate
    feats, _ = film.features(torch.as_tensor(splits.val[0].x[None, :200]))
    with torch.no_grad():
        base = film.head_with(feats)
        moved = film.head_with(feats, torch.full((film.cfg.d_z,), 0.5))
        assert float((moved - base).abs().max()) > 1e-3
        gamma, beta = film.film(film.z0)
    assert float((gamma - 1).abs().max()) < 1e-6
    assert float(beta.abs().max()) < 1e-6
    with pytest.raises(ValueError, match="init_from 'both'"):
        pretrain_film(splits, film_recipe(**SMALL, init_from="both"))


def test_graft_of_a_given_backbone_trains_nothing(tiny_bench: Path) -> None:
    from training.trainer import backbone_recipe, train

    splits = load_splits(tiny_bench)
    cfg = film_recipe(**{**SMALL, "max_epochs": 1}, init_from="graft")
    lstm = train(splits, backbone_recipe(cfg)).model
    before = {k: v.clone() for k, v in lstm.state_dict().items()}
    film, hist = pretrain_film(splits, cfg, backbone=lstm)
    assert [h["epoch"] for h in hist] == [0]  # scored on the inner split, not trained
    for k, v in film.backbone.state_dict().items():
        assert (v == before[k]).all(), k
