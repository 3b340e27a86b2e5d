"""What the app lends the registry's commands, importable without SQLAlchemy (``tipforce
--help`` must stay light).

The registry imports neither the app nor onnxruntime, so the project's gated adapter
(``app.jobs.adapter``) reaches `tipforce contexts readapt` and `tipforce models alias
--readapt` by injection, not through a module-global slot: the root command
(``app/cli.py``) puts a ``Lent`` in its click context (``ctx.obj``), and the commands read it
with ``lent_adapter(ctx)``. A factory, so the models load only when a re-adapt runs. The
registry's commands under another root (tests, a bare ``registry.cli``) find nothing lent
and say so.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import typer

    from registry.contexts.flows import Adapter

__all__ = ["Lent", "lent_adapter"]


@dataclass(frozen=True)
class Lent:
    """What a root command lends the registry's commands (its click context's ``obj``)."""

    #: Builds the adapter re-adaptation uses when the command names none (``--adapt``).
    adapter_factory: Callable[[], Adapter] | None = None


def lent_adapter(ctx: typer.Context) -> Adapter | None:
    """Return a fresh adapter from the running command's root context, or None."""
    lent = ctx.find_root().obj
    if isinstance(lent, Lent) and lent.adapter_factory is not None:
        return lent.adapter_factory()
    return None
