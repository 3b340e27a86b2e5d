"""The served model as an architecture: the paper's LSTM with FiLM between its layers and head.

``lstm_film`` is built like the other five (``build_model("lstm_film", d_z=8)``), trained by
the one loop (``training/trainer.py``; ``TrainConfig.init_from`` chooses joint pretraining
or a graft on a trained LSTM) and saved in the one checkpoint format.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from training.film import FiLMConfig, FiLMModel
from training.models.lstm import LSTMConfig, LSTMModel


@dataclass
class LSTMFiLMConfig:
    """Sizes of the LSTM backbone (``LSTMConfig``'s fields) and of its FiLM projectors."""

    n_features: int = 24
    hidden: int = 64
    head_hidden: int = 32
    head_norm: str = "layer"  # the backbone head's normalisation (LSTMConfig.head_norm)
    d_z: int = 8  # the context vector's size
    film_hidden: int = 64  # the projectors' hidden width

    def lstm(self) -> LSTMConfig:
        """Return the backbone's config."""
        return LSTMConfig(n_features=self.n_features, hidden=self.hidden,
                          head_hidden=self.head_hidden, head_norm=self.head_norm)

    def film(self) -> FiLMConfig:
        """Return the projectors' config (they modulate both layers' states: 2 · hidden)."""
        return FiLMConfig(d_z=self.d_z, d_h=2 * self.hidden, hidden=self.film_hidden)

    @classmethod
    def from_parts(cls, lstm: dict[str, Any], film: dict[str, Any]) -> LSTMFiLMConfig:
        """Build the config from a backbone and a FiLM config dict (the older checkpoints')."""
        return cls(**lstm, d_z=int(film["d_z"]), film_hidden=int(film.get("hidden", 64)))

    @classmethod
    def of(cls, model: FiLMModel) -> LSTMFiLMConfig:
        """Return the config of a built model (a grafted one included)."""
        backbone: LSTMModel = model.backbone  # type: ignore[assignment]
        return cls.from_parts(dataclasses.asdict(backbone.config), model.config_dict())


def build_lstm_film(config: LSTMFiLMConfig) -> FiLMModel:
    """Build the backbone, then FiLM on it (the order the random initialisation follows)."""
    return FiLMModel(LSTMModel(config.lstm()), config.film())
