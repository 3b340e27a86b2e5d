"""Trainer: it learns, it repeats bit for bit, early stopping restores the best epoch."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from training.data import load_splits
from training.trainer import TrainConfig, inner_split, train, train_mode, validation_loss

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
    cfg = TrainConfig(arch="cnn", model=SMALL["cnn"], **FAST)
    res = train(splits, cfg)
    _, stop = inner_split(splits.train, cfg.inner_val_fraction, cfg.seed)
    mse, _ = validation_loss(res.model, stop, "conv", 40, 1, splits.norm.y_std)
    assert mse == pytest.approx(min(h.val_loss for h in res.history), rel=1e-5)


def test_early_stopping_never_sees_the_validation_trials(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    fit, stop = inner_split(splits.train, 0.15, seed=0)
    names = {t.name for t in fit} | {t.name for t in stop}
    assert names == {t.name for t in splits.train}
    assert not {t.name for t in fit} & {t.name for t in stop}
    assert len(stop) >= 1
    assert not names & {t.name for t in splits.val}
    cfg = TrainConfig(arch="mlp", model=SMALL["mlp"], **{**FAST, "max_epochs": 2})
    # Destroying the validation labels cannot change training: they are only scored.
    poisoned = load_splits(tiny_bench)
    for tr in poisoned.val:
        tr.y[:] = 1e3
    a, b = train(splits, cfg), train(poisoned, cfg)
    assert [h.val_loss for h in a.history] == [h.val_loss for h in b.history]
    for va, vb in zip(a.model.state_dict().values(), b.model.state_dict().values(),
                      strict=True):
        assert torch.equal(va, vb)


def test_window_recipe_puts_several_labels_on_each_window(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    base = {**FAST, "max_epochs": 1, "windows_per_epoch": 256, "labels_per_window": 20}
    seq = train(splits, TrainConfig(arch="lstm", model=SMALL["lstm"], **base))
    win = train(splits, TrainConfig(arch="mlp", model=SMALL["mlp"], **base))
    assert train_mode(seq.config) == "seqwin"
    assert train_mode(win.config) == "window"
    # K labels per window after the burn-in (fewer only where a window overlaps a trial's
    # edge padding)
    assert 0.9 * 256 * 20 < seq.history[0].samples <= 256 * 20
    assert win.history[0].samples <= 256  # one label per window
    tb = TrainConfig(arch="lstm", formulation="tbptt")
    assert train_mode(tb) == "stream"  # TBPTT stays available


def test_naive_formulation_is_per_window(tiny_bench: Path) -> None:
    splits = load_splits(tiny_bench)
    res = train(splits, TrainConfig(arch="lstm", formulation="naive", model=SMALL["lstm"],
                                    **{**FAST, "max_epochs": 1, "windows_per_epoch": 1000}))
    assert res.history[0].samples == 1000  # one loss term per window, windows_per_epoch
    with pytest.raises(ValueError, match="unknown formulation 'fast'"):
        train(splits, TrainConfig(formulation="fast"))
