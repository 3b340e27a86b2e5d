"""`tipforce models|contexts|db|keys`: the registry's command line.

Where a command names contexts, ``--context LABEL=VALUE`` (repeatable, or pairs joined by
commas) gives their labels; ``--surface`` and ``--tool`` stay for swab contexts.

Heavy imports (SQLAlchemy, Alembic) happen inside command bodies so `tipforce --help`
stays fast.
"""

from __future__ import annotations

import typer

from registry.cli import readapt as _readapt  # noqa: F401 (adds `contexts readapt`)
from registry.cli import versions as _versions  # noqa: F401 (adds `models delete|tag`)
from registry.cli.contexts import contexts_app
from registry.cli.db import db_app
from registry.cli.keys import keys_app
from registry.cli.models import models_app

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add the registry's command groups to the root `tipforce` app."""
    app.add_typer(models_app, name="models")
    app.add_typer(contexts_app, name="contexts")
    app.add_typer(db_app, name="db")
    app.add_typer(keys_app, name="keys")
