"""The paper's LSTM: 2 layers × 64, both layers' hidden states concatenated, small head.

Built from two single-layer ``nn.LSTM`` modules (``lstm1``, ``lstm2``) rather than one
2-layer module so the per-step features of *both* layers are available at every time
step (FiLM and the streaming server need them); the parameter count (60,545) is the
same as a 2-layer ``nn.LSTM`` plus the head.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

LayerState = tuple[torch.Tensor, torch.Tensor]
State = tuple[LayerState, LayerState]


@dataclass
class LSTMConfig:
    """Sizes of the LSTM estimator."""

    n_features: int = 24
    hidden: int = 64
    head_hidden: int = 32
    # The head's normalisation: "layer" (the paper's head, what the server's numpy/ONNX
    # head implements) or "batch" (running statistics at inference, so a uniform FiLM gain
    # reaches the output instead of being normalised away; a study option, see
    # docs/results/adaptation/head_norm.md).
    head_norm: str = "layer"


class TokenBatchNorm(nn.BatchNorm1d):
    """BatchNorm over the last axis of (..., C) inputs (every step of every window a sample)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalise x (..., C) with batch statistics (train) or running ones (eval)."""
        out: torch.Tensor = super().forward(x.reshape(-1, x.shape[-1])).reshape(x.shape)
        return out


def head_norm(kind: str, width: int) -> nn.Module:
    """Return the head's normalisation layer, or raise ValueError naming the choices."""
    if kind == "layer":
        return nn.LayerNorm(width)
    if kind == "batch":
        return TokenBatchNorm(width)
    raise ValueError(f"head_norm {kind!r}: expected layer or batch")


class LSTMModel(nn.Module):
    """Two stacked LSTM layers; the head reads the concatenation of both hidden states."""

    def __init__(self, config: LSTMConfig | None = None) -> None:
        super().__init__()
        self.config = config or LSTMConfig()
        c = self.config
        self.lstm1 = nn.LSTM(c.n_features, c.hidden, batch_first=True)
        self.lstm2 = nn.LSTM(c.hidden, c.hidden, batch_first=True)
        self.readout = nn.Sequential(
            nn.Linear(2 * c.hidden, c.head_hidden),
            head_norm(c.head_norm, c.head_hidden),
            nn.ReLU(),
            nn.Linear(c.head_hidden, 1),
        )

    @property
    def d_h(self) -> int:
        """Width of the concatenated state the head reads (128 by default)."""
        return 2 * self.config.hidden

    def features(self, x: torch.Tensor, state: State | None = None
                 ) -> tuple[torch.Tensor, State]:
        """Return per-step features (B, T, 2·hidden) and the final ((h1, c1), (h2, c2))."""
        s1, s2 = state if state is not None else (None, None)
        h1, s1_out = self.lstm1(x, s1)  # (B, T, H)
        h2, s2_out = self.lstm2(h1, s2)  # (B, T, H)
        return torch.cat([h1, h2], dim=-1), (s1_out, s2_out)

    def head(self, h: torch.Tensor) -> torch.Tensor:
        """Map features (..., 2·hidden) to normalised force (...)."""
        out: torch.Tensor = self.readout(h).squeeze(-1)
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict the normalised force at the last step of each window, (B, T, F) -> (B,)."""
        feats, _ = self.features(x)
        return self.head(feats[:, -1])

    def forward_seq(self, x: torch.Tensor, state: State | None = None
                    ) -> tuple[torch.Tensor, State]:
        """Predict at every step carrying state: (B, L, F) -> ((B, L), final state)."""
        feats, state_out = self.features(x, state)
        return self.head(feats), state_out
