"""TCN (Bai et al. 2018): residual blocks of two dilated causal convolutions each."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from training.models.cnn import CausalConv1d


@dataclass
class TCNConfig:
    """Sizes of the TCN; the defaults give 132,193 parameters (paper: 133,953), field 125."""

    n_features: int = 24
    channels: int = 68
    kernel: int = 3
    dilations: list[int] = field(default_factory=lambda: [1, 2, 4, 8, 16])
    dropout: float = 0.0


class TemporalBlock(nn.Module):
    """Two dilated causal convolutions with ReLU and a residual (1×1 when widths differ)."""

    def __init__(self, c_in: int, c_out: int, kernel: int, dilation: int,
                 dropout: float) -> None:
        super().__init__()
        self.net = nn.Sequential(
            CausalConv1d(c_in, c_out, kernel, dilation), nn.ReLU(), nn.Dropout(dropout),
            CausalConv1d(c_out, c_out, kernel, dilation), nn.ReLU(), nn.Dropout(dropout),
        )
        self.skip: nn.Module = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Apply the block to (B, C, L)."""
        return torch.relu(self.net(x) + self.skip(x))


class TCNModel(nn.Module):
    """Stack of temporal blocks with exponentially growing dilation and a linear head."""

    def __init__(self, config: TCNConfig | None = None) -> None:
        super().__init__()
        self.config = config or TCNConfig()
        c = self.config
        blocks: list[nn.Module] = []
        width = c.n_features
        for d in c.dilations:
            blocks.append(TemporalBlock(width, c.channels, c.kernel, d, c.dropout))
            width = c.channels
        self.blocks = nn.Sequential(*blocks)
        self.readout = nn.Linear(c.channels, 1)

    @property
    def receptive_field(self) -> int:
        """Number of past samples (including the current) an output depends on."""
        return 1 + 2 * (self.config.kernel - 1) * sum(self.config.dilations)

    def forward_seq(self, x: torch.Tensor) -> torch.Tensor:
        """Predict at every step: (B, L, F) -> (B, L)."""
        h = self.blocks(x.transpose(1, 2))  # (B, C, L)
        out: torch.Tensor = self.readout(h.transpose(1, 2)).squeeze(-1)
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict at the last step of each window, (B, T, F) -> (B,)."""
        return self.forward_seq(x[:, -self.receptive_field:])[:, -1]
