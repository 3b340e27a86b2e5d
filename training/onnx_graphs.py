"""The torch modules that are traced into the ONNX artifact set (see training/export.py).

Every graph takes *raw* robot states and returns force in ADC counts: the input and
output normalisation are folded in, so a caller needs only the artifacts. The head is
split into its shared trunk (Linear → LayerNorm → ReLU) and its readout (Linear(32, 1)),
and the readout's weights are per-row inputs, so contexts that own a readout copy
(``z+readout`` adaptation) still mix freely in one batch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from training.film import FiLMModel


@dataclass
class HeadParts:
    """The head of the contracts' LSTMModel, found by shape: fc (128→32), norm, readout."""

    fc: nn.Linear
    norm: nn.LayerNorm
    readout: nn.Linear

    def trunk(self, h: Tensor) -> Tensor:
        """Return the readout's input relu(LN(fc(h))), (..., 32)."""
        return torch.relu(self.norm(self.fc(h)))


def split_head(model: FiLMModel) -> HeadParts:
    """Find the head's layers in the backbone and check they reproduce ``backbone.head``."""
    mods = list(model.backbone.modules())
    d_h = model.cfg.d_h
    fcs = [m for m in mods if isinstance(m, nn.Linear) and m.in_features == d_h]
    norms = [m for m in mods if isinstance(m, nn.LayerNorm)]
    outs = [m for m in mods if isinstance(m, nn.Linear) and m.out_features == 1]
    if len(fcs) != 1 or len(norms) != 1 or len(outs) != 1:
        raise ValueError(
            f"backbone head not recognised: expected one Linear({d_h}, n), one LayerNorm and "
            f"one Linear(n, 1), found {len(fcs)}, {len(norms)}, {len(outs)}; the head must be "
            "Linear → LayerNorm → ReLU → Linear(·, 1) as in the shared contracts")
    parts = HeadParts(fc=fcs[0], norm=norms[0], readout=outs[0])
    with torch.no_grad():
        h = torch.randn(7, d_h, generator=torch.Generator().manual_seed(0))
        ours = parts.readout(parts.trunk(h)).squeeze(-1)
        theirs = model.backbone.head(h)  # type: ignore[operator]
    if not torch.allclose(ours, theirs, atol=1e-5):
        raise ValueError("backbone.head is not Linear → LayerNorm → ReLU → Linear(·, 1); "
                         "update training/onnx_graphs.split_head to the new head")
    return parts


class _Base(nn.Module):
    """Normalisation constants and the model, shared by every exported graph."""

    def __init__(self, model: FiLMModel, x_mean: np.ndarray, x_std: np.ndarray,
                 y_mean: float, y_std: float) -> None:
        super().__init__()
        self.model = model
        self.parts = split_head(model)
        self.register_buffer("x_mean", torch.as_tensor(x_mean, dtype=torch.float32))
        self.register_buffer("x_inv_std", 1.0 / torch.as_tensor(x_std, dtype=torch.float32))
        self.y_mean = float(y_mean)
        self.y_std = float(y_std)

    x_mean: Tensor
    x_inv_std: Tensor

    def norm_x(self, x: Tensor) -> Tensor:
        return (x - self.x_mean) * self.x_inv_std

    def force(self, feats: Tensor, gamma: Tensor, beta: Tensor, w: Tensor, b: Tensor) -> Tensor:
        """FiLM + trunk + per-row readout → ADC. feats (B,[T,]128), w (B,32), b (B,)."""
        if feats.dim() == 3:
            gamma, beta, w, b = gamma[:, None], beta[:, None], w[:, None], b[:, None]
        s = self.parts.trunk(gamma * feats + beta)
        y = (s * w).sum(-1) + b
        return y * self.y_std + self.y_mean

    def state(self, h1: Tensor, c1: Tensor, h2: Tensor, c2: Tensor
              ) -> tuple[tuple[Tensor, Tensor], tuple[Tensor, Tensor]]:
        return ((h1[None], c1[None]), (h2[None], c2[None]))


class WindowGraph(_Base):
    """Window (B,T,24) + per-row γ, β, readout → force at the last sample (B,)."""

    def forward(self, x: Tensor, gamma: Tensor, beta: Tensor, readout_w: Tensor,
                readout_b: Tensor) -> Tensor:
        feats, _ = self.model.features(self.norm_x(x))
        return self.force(feats[:, -1], gamma, beta, readout_w, readout_b)


class WindowZGraph(_Base):
    """Window (B,T,24) + per-row z (B,d_z) → force (B,), with the shared readout."""

    def forward(self, x: Tensor, z: Tensor) -> Tensor:
        feats, _ = self.model.features(self.norm_x(x))
        gamma, beta = self.model.film(z)
        ro = self.parts.readout
        w = ro.weight[0].expand(z.shape[0], -1)
        b = ro.bias.expand(z.shape[0])
        return self.force(feats[:, -1], gamma, beta, w, b)


class StepGraph(_Base):
    """Chunk (B,T,24) with per-layer h/c (B,64) in and out → force at every sample (B,T)."""

    def forward(self, x: Tensor, h1: Tensor, c1: Tensor, h2: Tensor, c2: Tensor,
                gamma: Tensor, beta: Tensor, readout_w: Tensor, readout_b: Tensor
                ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        feats, ((h1n, c1n), (h2n, c2n)) = self.model.features(
            self.norm_x(x), self.state(h1, c1, h2, c2))
        y = self.force(feats, gamma, beta, readout_w, readout_b)
        return y, h1n[0], c1n[0], h2n[0], c2n[0]


class EncoderGraph(_Base):
    """Window (B,T,24) → context-free features of the last sample (B,128)."""

    def forward(self, x: Tensor) -> Tensor:
        feats, _ = self.model.features(self.norm_x(x))
        out: Tensor = feats[:, -1]
        return out


class EncoderStepGraph(_Base):
    """Chunk (B,T,24) with h/c in and out → features at every sample (B,T,128)."""

    def forward(self, x: Tensor, h1: Tensor, c1: Tensor, h2: Tensor, c2: Tensor
                ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        feats, ((h1n, c1n), (h2n, c2n)) = self.model.features(
            self.norm_x(x), self.state(h1, c1, h2, c2))
        return feats, h1n[0], c1n[0], h2n[0], c2n[0]


class HeadGraph(_Base):
    """Features (N,128) + per-row γ, β, readout → force (N,)."""

    def forward(self, features: Tensor, gamma: Tensor, beta: Tensor, readout_w: Tensor,
                readout_b: Tensor) -> Tensor:
        return self.force(features, gamma, beta, readout_w, readout_b)


class FiLMGraph(_Base):
    """Contexts z (B,d_z) → (γ, β), each (B,128): precompute once per context."""

    def forward(self, z: Tensor) -> tuple[Tensor, Tensor]:
        g, b = self.model.film(z)
        return g, b


GraphFactory = Callable[..., _Base]
