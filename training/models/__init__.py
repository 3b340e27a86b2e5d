"""Architectures by name: each has a dataclass config and a module; ``build_model`` makes one."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from torch import nn

from training.models.cnn import CNNConfig, CNNModel
from training.models.lstm import LSTMConfig, LSTMModel
from training.models.lstm_film import LSTMFiLMConfig, build_lstm_film
from training.models.mlp import MLPConfig, MLPModel
from training.models.tcn import TCNConfig, TCNModel
from training.models.transformer import TransformerConfig, TransformerModel

__all__ = [
    "ARCHITECTURES",
    "TABLE1",
    "Architecture",
    "architecture",
    "build_model",
    "config_from_dict",
    "count_parameters",
]


@dataclass(frozen=True)
class Architecture:
    """An architecture: its config class, module class and how it is trained efficiently."""

    name: str
    config_cls: type[Any]
    model_cls: Callable[..., nn.Module]
    # "stream": recurrent, state carried over chunks; "conv": causal, whole chunks at once;
    # "window": one forward per window (unfolded windows).
    mode: str
    label: str
    # Compared in Table I (the five estimators); the served lstm_film is Table IV's model.
    in_table1: bool = True


ARCHITECTURES: dict[str, Architecture] = {
    a.name: a
    for a in (
        Architecture("mlp", MLPConfig, MLPModel, "window", "MLP (baseline)"),
        Architecture("cnn", CNNConfig, CNNModel, "conv", "CNN (1D-Conv)"),
        Architecture("tcn", TCNConfig, TCNModel, "conv", "TCN"),
        Architecture("transformer", TransformerConfig, TransformerModel, "window",
                     "Transformer"),
        Architecture("lstm", LSTMConfig, LSTMModel, "stream", "LSTM (ours)"),
        Architecture("lstm_film", LSTMFiLMConfig, build_lstm_film, "stream",
                     "LSTM + FiLM (served)", in_table1=False),
    )
}
#: The architectures Table I compares, in its order.
TABLE1: tuple[str, ...] = tuple(n for n, a in ARCHITECTURES.items() if a.in_table1)


def architecture(name: str) -> Architecture:
    """Return the architecture called ``name`` or raise ValueError listing valid names."""
    try:
        return ARCHITECTURES[name]
    except KeyError:
        raise ValueError(
            f"unknown architecture {name!r}; expected one of {', '.join(ARCHITECTURES)}"
        ) from None


def config_from_dict(name: str, values: Mapping[str, Any] | None = None) -> Any:
    """Build the config of architecture ``name``, keeping only fields it has."""
    cls = architecture(name).config_cls
    fields = {f.name for f in dataclasses.fields(cls)}
    values = dict(values or {})
    unknown = sorted(set(values) - fields)
    if unknown:
        raise ValueError(
            f"{name} config has no field(s) {unknown}; valid fields: {sorted(fields)}"
        )
    return cls(**values)


def build_model(name: str, config: Any | None = None, **overrides: Any) -> nn.Module:
    """Build architecture ``name`` from a config (or its defaults plus ``overrides``)."""
    arch = architecture(name)
    if config is None:
        config = config_from_dict(name, overrides)
    elif overrides:
        config = dataclasses.replace(config, **overrides)
    return arch.model_cls(config)


def count_parameters(model: nn.Module) -> int:
    """Return the number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
