"""MLP baseline on the flattened window (T × F inputs)."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn


@dataclass
class MLPConfig:
    """Sizes of the MLP; 2400→256→256→256→1 (T = 100) has the paper's 746,497 parameters."""

    n_features: int = 24
    T: int = 100
    hidden: list[int] = field(default_factory=lambda: [256, 256, 256])
    dropout: float = 0.0


class MLPModel(nn.Module):
    """Fully connected network on the flattened window; it sees no more than T samples."""

    def __init__(self, config: MLPConfig | None = None) -> None:
        super().__init__()
        self.config = config or MLPConfig()
        c = self.config
        layers: list[nn.Module] = []
        width = c.n_features * c.T
        for h in c.hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            if c.dropout > 0:
                layers.append(nn.Dropout(c.dropout))
            width = h
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)

    @property
    def window(self) -> int:
        """Number of past samples the model sees."""
        return self.config.T

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict the normalised force at the window end, (B, T, F) -> (B,)."""
        if x.shape[1] != self.config.T:
            raise ValueError(
                f"MLP built for windows of T={self.config.T}, got T={x.shape[1]}; "
                "rebuild it with MLPConfig(T=...)"
            )
        out: torch.Tensor = self.net(x.flatten(1)).squeeze(-1)
        return out
