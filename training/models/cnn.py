"""1D-CNN: a plain stack of causal convolutions (no dilation), so a short receptive field.

Causal padding makes the output at step t depend only on samples ≤ t, so the same
network runs on a whole chunk at once (one output per sample) during training and on a
window at inference; both give identical values once the window covers the receptive
field.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F


@dataclass
class CNNConfig:
    """Sizes of the CNN; the defaults give 69,345 parameters (paper: 69,633)."""

    n_features: int = 24
    channels: int = 64
    layers: int = 3
    kernel: int = 7
    head_hidden: int = 16


class CausalConv1d(nn.Conv1d):
    """Conv1d padded on the left only: output length equals input length."""

    def __init__(self, c_in: int, c_out: int, kernel: int, dilation: int = 1) -> None:
        super().__init__(c_in, c_out, kernel, dilation=dilation)
        self.left = (kernel - 1) * dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Convolve (B, C, L) causally."""
        return super().forward(F.pad(x, (self.left, 0)))


class CNNModel(nn.Module):
    """Causal convolution stack with a small per-step head."""

    def __init__(self, config: CNNConfig | None = None) -> None:
        super().__init__()
        self.config = config or CNNConfig()
        c = self.config
        convs: list[nn.Module] = []
        width = c.n_features
        for _ in range(c.layers):
            convs += [CausalConv1d(width, c.channels, c.kernel), nn.ReLU()]
            width = c.channels
        self.convs = nn.Sequential(*convs)
        self.readout = nn.Sequential(
            nn.Linear(c.channels, c.head_hidden), nn.ReLU(), nn.Linear(c.head_hidden, 1)
        )

    @property
    def receptive_field(self) -> int:
        """Number of past samples (including the current) an output depends on."""
        return 1 + self.config.layers * (self.config.kernel - 1)

    def forward_seq(self, x: torch.Tensor) -> torch.Tensor:
        """Predict at every step: (B, L, F) -> (B, L)."""
        h = self.convs(x.transpose(1, 2))  # (B, C, L)
        out: torch.Tensor = self.readout(h.transpose(1, 2)).squeeze(-1)
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict at the last step of each window, (B, T, F) -> (B,)."""
        return self.forward_seq(x[:, -self.receptive_field:])[:, -1]
