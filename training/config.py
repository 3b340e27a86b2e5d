"""``TrainConfig``: everything that decides a training run, for every architecture.

One config for the five Table I estimators and the served ``lstm_film``; how the FiLM
model starts is ``init_from`` (as nanoGPT's): ``"scratch"`` trains everything from random
weights (for ``lstm_film``, the paper's joint pretraining of backbone, projectors, head and
z₀), ``"graft"`` trains the LSTM by this same recipe and grafts FiLM on it as the identity
at z₀ (``training/film.py graft_film``; what the server hosts).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

INIT_FROM = ("scratch", "graft")


@dataclass
class TrainConfig:
    """Everything that decides a training run (recorded in the checkpoint)."""

    arch: str = "lstm"
    model: dict[str, Any] = field(default_factory=dict)  # overrides of the model config
    T: int = 100  # window length (window models), burn-in (sequence models), evaluation
    formulation: str = "windows"  # the shared recipe; "tbptt"/"efficient" or "naive"
    labels_per_window: int = 100  # K: labelled steps after the burn-in (sequence models)
    inner_val_fraction: float = 0.15  # training trials held back for early stopping
    score_heldout: bool = False  # record splits.val RMSE per epoch (never used to decide)
    lr: float = 1e-3
    weight_decay: float = 0.0
    grad_clip: float = 1.0
    lr_decay: float = 0.5  # multiply lr by this when val loss stalls for lr_patience epochs
    lr_patience: int = 2
    max_epochs: int = 40
    patience: int = 6
    max_minutes: float | None = None  # cap on training, counted on budget_clock
    budget_clock: str = "cpu"  # "cpu": process CPU time / threads; "wall" (training/budget.py)
    seed: int = 0
    # One thread: on a shared 2-core machine a second OpenMP thread mostly spin-waits.
    threads: int = 1
    # stream mode (recurrent)
    stream_batch: int = 16
    seg_len: int = 3000
    chunk: int = 300
    burn_in: int = 300
    # conv mode (causal convolutions)
    conv_batch: int = 32
    conv_chunk: int = 512
    # the window recipe (all architectures), window mode and naive. Fixed for issue #14
    # before any table was trained with it; profiled on the shared 2-core machine: the LSTM
    # does ~200 windows of T + K = 200 per second, so an epoch of 10k windows takes ~50 s.
    window_batch: int = 64
    train_stride: int = 4  # window models: a random 1-in-k subset of windows each epoch
    windows_per_epoch: int | None = 10_000
    val_stride: int = 4  # validation windows used for early stopping (window mode)
    # How a recurrent model learns a trial's first samples (formulations.seq_window_batches):
    # "pad" (edge padding, the swab benchmark's recipe), "zero" (a zero state at the first
    # sample, as a stream serves it), "auto" ("zero" for data of any schema but the swab's,
    # whose trials start at rest).
    trial_start: str = "auto"
    # How the weights start: "scratch", or "graft" (lstm_film only; see the module's doc).
    init_from: str = "scratch"

    def recipe(self) -> dict[str, Any]:
        """Return the settings every architecture shares under this config (for reports)."""
        keys = ("formulation", "T", "labels_per_window", "lr", "weight_decay", "grad_clip",
                "lr_decay", "lr_patience", "max_epochs", "patience", "max_minutes", "budget_clock",
                "window_batch", "windows_per_epoch", "inner_val_fraction", "val_stride")
        return {k: getattr(self, k) for k in keys}

    def check(self) -> None:
        """Raise ValueError when ``init_from`` does not fit the architecture."""
        if self.init_from not in INIT_FROM:
            raise ValueError(f"init_from {self.init_from!r}: expected {' or '.join(INIT_FROM)}")
        if self.init_from == "graft" and self.arch != "lstm_film":
            raise ValueError(f"init_from 'graft' grafts FiLM on an LSTM: it needs arch "
                             f"lstm_film, not {self.arch!r}")
