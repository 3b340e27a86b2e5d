"""Transformer encoder over the window; the newest token's output predicts the force.

The window is cut into non-overlapping patches of ``patch`` samples, one token each (as in
PatchTST): attention over T/patch tokens instead of T keeps the cost of a 100-sample
window affordable on two CPU cores, and the newest patch ends at the window's last sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn


@dataclass
class TransformerConfig:
    """Sizes of the encoder; the defaults give 108,737 parameters (paper: 104,129)."""

    n_features: int = 24
    T: int = 100
    patch: int = 4
    d_model: int = 64
    heads: int = 4
    layers: int = 3
    ff: int = 128
    head_hidden: int = 32
    dropout: float = 0.0


def sinusoidal_positions(length: int, dim: int) -> torch.Tensor:
    """Return fixed sinusoidal position codes (length, dim), counted back from the end."""
    # Positions count backwards from the newest sample so any window length T shares the
    # code of "k samples ago".
    pos = torch.arange(length - 1, -1, -1, dtype=torch.float32).unsqueeze(1)
    div = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    pe = torch.zeros(length, dim)
    pe[:, 0::2] = torch.sin(pos * div)
    pe[:, 1::2] = torch.cos(pos * div)
    return pe


class TransformerModel(nn.Module):
    """Linear embedding + fixed positions + pre-norm encoder layers + MLP head."""

    def __init__(self, config: TransformerConfig | None = None) -> None:
        super().__init__()
        self.config = config or TransformerConfig()
        c = self.config
        if c.T % c.patch:
            raise ValueError(f"window T={c.T} is not a multiple of patch={c.patch}")
        self.embed = nn.Linear(c.n_features * c.patch, c.d_model)
        layer = nn.TransformerEncoderLayer(
            c.d_model, c.heads, c.ff, c.dropout, batch_first=True, norm_first=True
        )
        # enable_nested_tensor only matters with padding masks, and warns for norm_first.
        self.encoder = nn.TransformerEncoder(layer, c.layers, enable_nested_tensor=False)
        self.readout = nn.Sequential(
            nn.Linear(c.d_model, c.head_hidden), nn.ReLU(), nn.Linear(c.head_hidden, 1)
        )
        self.register_buffer("pe", sinusoidal_positions(c.T // c.patch, c.d_model),
                             persistent=False)

    @property
    def window(self) -> int:
        """Number of past samples the model sees."""
        return self.config.T

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict the normalised force at the window end, (B, T, F) -> (B,)."""
        B, T, F = x.shape
        P = self.config.patch
        if T % P:
            raise ValueError(f"window length {T} is not a multiple of patch={P}")
        n = T // P
        pe: torch.Tensor = self.pe  # type: ignore[assignment]
        if n > pe.shape[0]:
            pe = sinusoidal_positions(n, self.config.d_model).to(x.device)
        h = self.embed(x.reshape(B, n, P * F)) + pe[-n:]  # (B, T/P, D)
        h = self.encoder(h)
        out: torch.Tensor = self.readout(h[:, -1]).squeeze(-1)
        return out
