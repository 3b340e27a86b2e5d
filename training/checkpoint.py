"""Checkpoints are plain dicts of tensors and primitives, never a pickled module.

``torch.save({"state_dict", "config", "arch", "normalisation", "features", "T",
"data_digest", "code_version", ...}, path)``; ``load_checkpoint`` rebuilds the model
from its architecture name and config, so loading works with ``weights_only=True``.
"""

from __future__ import annotations

import dataclasses
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import nn

from signals.errors import TipforceError
from training.data import Normalisation
from training.models import build_model, config_from_dict

CHECKPOINT_SCHEMA = "tipforce.checkpoint/1"
REQUIRED = ("state_dict", "config", "arch", "normalisation", "features", "T", "data_digest",
            "code_version")


class CheckpointError(TipforceError, ValueError):
    """A checkpoint file is missing, unreadable or lacks required entries."""


def code_version() -> str:
    """Return the package version plus the git commit (and ``+dirty``) when available."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("tipforce")
    except PackageNotFoundError:
        ver = "unknown"
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, text=True,
                             capture_output=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=here,
                               text=True, capture_output=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ver
    return f"{ver}+g{rev}{'.dirty' if dirty else ''}"


@dataclass
class Checkpoint:
    """A loaded checkpoint: the rebuilt model (eval mode) and what it was trained on."""

    model: nn.Module
    arch: str
    config: Any
    normalisation: Normalisation
    features: list[str]
    T: int
    data_digest: str
    code_version: str
    extra: dict[str, Any] = field(default_factory=dict)


def save_checkpoint(path: str | Path, *, model: nn.Module, arch: str, config: Any,
                    normalisation: Normalisation, features: list[str], T: int,
                    data_digest: str, **extra: Any) -> Path:
    """Write a checkpoint dict; ``extra`` entries (train config, metrics) must be plain data."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "schema": CHECKPOINT_SCHEMA,
        "state_dict": model.state_dict(),
        "config": dataclasses.asdict(config),
        "arch": arch,
        "normalisation": normalisation.to_dict(),
        "features": list(features),
        "T": int(T),
        "data_digest": data_digest,
        "code_version": code_version(),
        **extra,
    }
    torch.save(doc, path)
    return path


def load_checkpoint_doc(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint's entries, checked, with an older layout brought up to this one."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint; train one with `tipforce train`")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        raise CheckpointError(f"{path}: not a readable checkpoint ({exc})") from exc
    if not isinstance(doc, dict):
        raise CheckpointError(f"{path}: expected a dict checkpoint, got {type(doc).__name__}")
    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {missing}; re-save it with "
                              "training.checkpoint.save_checkpoint")
    return _upgrade(doc)


def _upgrade(doc: dict[str, Any]) -> dict[str, Any]:
    """Bring an older FiLM checkpoint (config ``{"lstm", "film"}``, no schema) up to date."""
    config = doc["config"]
    if doc["arch"] == "lstm_film" and isinstance(config, dict) and "lstm" in config:
        from training.models.lstm_film import LSTMFiLMConfig

        new = LSTMFiLMConfig.from_parts(config["lstm"], config["film"])
        doc = {**doc, "config": dataclasses.asdict(new), "schema": CHECKPOINT_SCHEMA}
    return doc


def model_from_doc(doc: dict[str, Any]) -> nn.Module:
    """Rebuild a checkpoint's model from its architecture name and config (eval mode)."""
    config = config_from_dict(doc["arch"], doc["config"])
    model = build_model(doc["arch"], config)
    model.load_state_dict(doc["state_dict"])
    model.eval()
    return model


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Load a checkpoint written by ``save_checkpoint`` and rebuild its model."""
    doc = load_checkpoint_doc(path)
    model = model_from_doc(doc)
    config = config_from_dict(doc["arch"], doc["config"])
    extra = {k: v for k, v in doc.items() if k not in (*REQUIRED, "schema")}
    return Checkpoint(model, doc["arch"], config, Normalisation.from_dict(doc["normalisation"]),
                      list(doc["features"]), int(doc["T"]), str(doc["data_digest"]),
                      str(doc["code_version"]), extra)
