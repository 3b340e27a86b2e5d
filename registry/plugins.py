"""Slots the app fills in the registry, importable without SQLAlchemy (``tipforce --help``
must stay light): today the factory of the adapter `tipforce contexts readapt` uses when no
``--adapt`` is given. The registry imports neither the app nor onnxruntime, so the app
installs it when it assembles the CLI (``app.commands.register``); a factory, so the models
load only when a re-adapt runs."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

_default_adapter: Callable[[], Any] | None = None


def set_default_adapter(factory: Callable[[], Any] | None) -> None:
    """Install (or, with None, remove) the factory of the default re-adapt adapter."""
    global _default_adapter
    _default_adapter = factory


def default_adapter_factory() -> Callable[[], Any] | None:
    """Return the installed factory, or None."""
    return _default_adapter
