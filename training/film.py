"""FiLM context modulation of the LSTM state: h̃ = γ(z) ⊙ h + β(z) (paper eq. film_modulation).

The backbone is any module with the ``LSTMModel`` interface of the shared contracts
(``features(x, state) -> (feats (B,T,128), state)`` and ``head(h) -> force``). FiLM acts
*after* the recurrent layers and before the regression head, so the features of a window
do not depend on the context: adaptation can encode support windows once and optimise
z on the cached features (runtime/adapt.py).
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import torch
from torch import Tensor, nn

State = tuple[tuple[Tensor, Tensor], tuple[Tensor, Tensor]]

#: Shrink factor of the last projector layer's initial weights: keeps γ(0) ≈ 1 and
#: β(0) ≈ 0 (identity modulation) while the z-Jacobian stays full rank. A zero init
#: would give exact identity but a rank-1 z-Jacobian after single-context pretraining.
LAST_LAYER_INIT_SCALE = 0.1


class Backbone(Protocol):
    """The part of ``training.models.lstm.LSTMModel`` that FiLM relies on."""

    def features(self, x: Tensor, state: State | None = None) -> tuple[Tensor, State]: ...

    def head(self, h: Tensor) -> Tensor: ...

    def parameters(self, recurse: bool = True) -> Any: ...


@dataclass
class FiLMConfig:
    """Sizes of the context and the projectors."""

    d_z: int = 8
    d_h: int = 128
    hidden: int = 64


class Projector(nn.Module):
    """A two-layer projector d_z → hidden → d_h with a ReLU between (γ or β)."""

    def __init__(self, cfg: FiLMConfig, *, last_bias: float) -> None:
        super().__init__()
        self.fc1 = nn.Linear(cfg.d_z, cfg.hidden)
        self.fc2 = nn.Linear(cfg.hidden, cfg.d_h)
        with torch.no_grad():
            self.fc2.weight.mul_(LAST_LAYER_INIT_SCALE)
            self.fc2.bias.fill_(last_bias)

    def forward(self, z: Tensor) -> Tensor:
        """Map contexts (..., d_z) to modulation vectors (..., d_h)."""
        out: Tensor = self.fc2(torch.relu(self.fc1(z)))
        return out


class FiLM(nn.Module):
    """The γ and β projectors; γ's last bias is +1 so that z = 0 modulates ≈ identically."""

    def __init__(self, cfg: FiLMConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.gamma = Projector(cfg, last_bias=1.0)
        self.beta = Projector(cfg, last_bias=0.0)

    def forward(self, z: Tensor) -> tuple[Tensor, Tensor]:
        """Return (γ(z), β(z)), each (..., d_h)."""
        return self.gamma(z), self.beta(z)


class FiLMModel(nn.Module):
    """LSTM backbone + FiLM projectors + the backbone's head, with a learned baseline z₀."""

    def __init__(self, backbone: nn.Module, cfg: FiLMConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or FiLMConfig()
        self.backbone = backbone
        self.film = FiLM(self.cfg)
        # z₀: the baseline regime's context, learned jointly with θ during joint
        # pretraining (the paper's); 0 with identity modulation when grafted.
        self.z0 = nn.Parameter(torch.zeros(self.cfg.d_z))

    def _bb(self) -> Backbone:
        bb: Backbone = self.backbone  # type: ignore[assignment]
        return bb

    def features(self, x: Tensor, state: State | None = None) -> tuple[Tensor, State]:
        """Return the context-free LSTM features (B, T, d_h) and the final state."""
        return self._bb().features(x, state)

    def modulate(self, h: Tensor, gamma: Tensor, beta: Tensor) -> Tensor:
        """Apply FiLM: γ ⊙ h + β, with γ/β (d_h,) or broadcastable to h (..., d_h)."""
        return gamma * h + beta

    def head_with(self, h: Tensor, z: Tensor | None = None) -> Tensor:
        """Predict normalised force from features h (B, [T,] d_h) under context z."""
        z = self.z0 if z is None else z
        gamma, beta = self.film(z)
        if h.dim() == 3 and gamma.dim() == 2:  # per-row contexts over (B, T, d_h)
            gamma, beta = gamma[:, None, :], beta[:, None, :]
        return self._bb().head(self.modulate(h, gamma, beta))

    def forward(self, x: Tensor, z: Tensor | None = None) -> Tensor:
        """Predict the normalised force at the last sample of each window (B,)."""
        feats, _ = self.features(x)  # (B, T, d_h)
        return self.head_with(feats[:, -1], z)

    def forward_seq(self, x: Tensor, state: State | None = None,
                    z: Tensor | None = None) -> tuple[Tensor, State]:
        """Predict at every step carrying state: (B, L, F) → ((B, L), final state)."""
        feats, state_out = self.features(x, state)
        return self.head_with(feats, z), state_out

    def freeze_shared(self) -> None:
        """Freeze backbone, projectors, head and z₀ (everything shared between contexts)."""
        for p in self.parameters():
            p.requires_grad_(False)

    def config_dict(self) -> dict[str, Any]:
        """Return the FiLM config as a plain dict for checkpoints."""
        return asdict(self.cfg)


def graft_film(backbone: nn.Module, cfg: FiLMConfig | None = None, *,
               seed: int = 0) -> FiLMModel:
    """Wrap a copy of a trained backbone with FiLM that is the identity at z₀ = 0.

    The projectors keep their random (full-rank) weights; only their last biases are
    shifted so that γ(0) = 1 and β(0) = 0 up to float rounding. Under z₀ the grafted model
    predicts what the backbone predicts, so serving it costs no accuracy; a new regime's
    z then moves γ and β away from the identity along the projectors' random directions.
    (Pretraining on one regime cannot teach the projectors more: they only ever see z₀.)
    """
    model = film_from_backbone(backbone, cfg, seed=seed)
    with torch.no_grad():
        model.z0.zero_()
        gamma, beta = model.film(model.z0)
        model.film.gamma.fc2.bias.sub_(gamma - 1.0)
        model.film.beta.fc2.bias.sub_(beta)
    return model


def film_from_backbone(backbone: nn.Module, cfg: FiLMConfig | None = None, *,
                       seed: int = 0) -> FiLMModel:
    """Wrap a copy of a (possibly pretrained) backbone with freshly initialised FiLM."""
    torch.manual_seed(seed)
    return FiLMModel(copy.deepcopy(backbone), cfg)
