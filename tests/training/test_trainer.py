"""Trainer: it learns, it repeats bit for bit, early stopping restores the best epoch."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from training.data import load_splits
from training.trainer import TrainConfig, train, validation_loss

FAST = {"max_epochs": 3, "patience": 3, "lr": 5e-3, "stream_batch": 4, "seg_len": 450,
        "chunk": 150, "burn_in": 50, "conv_chunk": 128, "windows_per_epoch": 1500,
        "window_batch": 128, "val_stride": 8, "T": 40}

SMALL: dict[str, dict[str, object]] = {
    "lstm": {"hidden": 24}, "cnn": {"channels": 16}, "mlp": {"hidden": [64]},
    "tcn": {"channels": 16, "dilations": [1, 2, 4]},
    "transformer": {"layers": 1, "d_model": 32, "ff": 64},
}


@pytest.mark.parametrize("arch", ["lstm", "cnn", "tcn", "mlp", "transformer"])
def test_every_architecture_learns(tiny_bench: Path, arch: str) -> None:
    splits = load_splits(tiny_bench)
    model = SMALL[arch]
    res = train(splits, TrainConfig(arch=arch, model=model, **FAST))
    first, best = res.history[0].val_rmse_adc, res.history[res.best_epoch - 1].val_rmse_adc
    assert best < first or res.best_epoch == 1
    label_std = float(splits.norm.y_std)
    assert best < 0.9 * label_std, f"{arch}: val RMSE {best:.1f} vs label std {label_std:.1f}"


def test_same_seed_same_weights_other_seed_differs(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    cfg = TrainConfig(arch="lstm", model=SMALL["lstm"], **{**FAST, "max_epochs": 2})
    a, b = train(splits, cfg), train(splits, cfg)
    for (k, va), vb in zip(a.model.state_dict().items(), b.model.state_dict().values(),
                           strict=True):
        assert torch.equal(va, vb), k
    c = train(splits, TrainConfig(arch="lstm", model=SMALL["lstm"],
                                  **{**FAST, "max_epochs": 2, "seed": 1}))
    assert not torch.equal(a.model.lstm1.weight_ih_l0, c.model.lstm1.weight_ih_l0)


def test_best_epoch_is_restored(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    res = train(splits, TrainConfig(arch="cnn", model=SMALL["cnn"], **FAST))
    mse, _ = validation_loss(res.model, splits.val, "conv", 40, 1, splits.norm.y_std)
    assert mse == pytest.approx(min(h.val_loss for h in res.history), rel=1e-5)


def test_naive_formulation_is_per_window(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    res = train(splits, TrainConfig(arch="lstm", formulation="naive", model=SMALL["lstm"],
                                    **{**FAST, "max_epochs": 1}))
    assert res.history[0].samples == 1500  # one loss term per window, windows_per_epoch
    with pytest.raises(ValueError, match="expected efficient"):
        train(splits, TrainConfig(formulation="fast"))
