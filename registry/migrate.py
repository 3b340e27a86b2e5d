"""Schema migrations through Alembic, configured in code so they work from an install."""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path
from typing import Any

from alembic import command
from alembic.config import Config
from alembic.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Engine

log = logging.getLogger(__name__)


def migrations_dir() -> Path:
    """Return the directory of the installed ``migrations`` package, without importing it.

    The revisions sit above the registry (their env.py imports its tables), so the registry
    finds them as package data (``find_spec``), with no import arrow back up; Alembic loads
    env.py itself.
    """
    spec = importlib.util.find_spec("migrations")
    # The search locations rather than an origin: an editable install made before
    # migrations/ had an __init__.py maps it as a namespace package, which has no file.
    locations = list(spec.submodule_search_locations or ()) if spec is not None else []
    for entry in locations:
        path = Path(entry)
        if (path / "env.py").is_file():
            return path.resolve()
    raise RuntimeError(f"no Alembic env.py in the migrations package ({locations}); "
                       "reinstall tipforce (`pip install -e .`)")


def alembic_config(engine: Engine) -> Config:
    """Build an Alembic config whose env.py runs on a connection of this engine."""
    cfg = Config()
    cfg.set_main_option("script_location", str(migrations_dir()))
    # '%' is Alembic's interpolation character; a password may contain one.
    cfg.set_main_option("sqlalchemy.url",
                        engine.url.render_as_string(hide_password=False).replace("%", "%%"))
    return cfg


def _with_connection(engine: Engine, action: Any, *args: Any) -> None:
    cfg = alembic_config(engine)
    with engine.connect() as conn:
        sqlite = engine.dialect.name == "sqlite"
        if sqlite:
            # Batch migrations rebuild SQLite tables (copy, drop, rename); with foreign keys
            # on, dropping a parent would cascade into its children. The pragma only takes
            # effect outside a transaction, so set it on the raw connection before BEGIN.
            conn.connection.driver_connection.execute("PRAGMA foreign_keys = OFF")  # type: ignore[union-attr]
        try:
            with conn.begin():
                cfg.attributes["connection"] = conn
                action(cfg, *args)
                if sqlite:
                    broken = conn.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
                    if broken:
                        raise RuntimeError(f"migration left dangling foreign keys: {broken[:5]}")
        finally:
            if sqlite:
                conn.connection.driver_connection.execute("PRAGMA foreign_keys = ON")  # type: ignore[union-attr]


def upgrade(engine: Engine, revision: str = "head") -> None:
    """Upgrade the database to a revision (default: the latest)."""
    _with_connection(engine, command.upgrade, revision)
    log.info("database upgraded to %s", revision)


def downgrade(engine: Engine, revision: str) -> None:
    """Downgrade the database to a revision (``base`` drops every table)."""
    _with_connection(engine, command.downgrade, revision)
    log.info("database downgraded to %s", revision)


def current_revision(engine: Engine) -> str | None:
    """Return the database's current revision, or None if it was never migrated."""
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def head_revision(engine: Engine) -> str | None:
    """Return the latest revision the installed migrations define."""
    return ScriptDirectory.from_config(alembic_config(engine)).get_current_head()


def is_up_to_date(engine: Engine) -> bool:
    """Return whether the database is at the latest revision."""
    return current_revision(engine) == head_revision(engine)


def schema_diff(engine: Engine) -> list[Any]:
    """Return Alembic's differences between the database and the ORM (empty when equal)."""
    from alembic.autogenerate import compare_metadata

    from registry.schema import metadata

    with engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        return list(compare_metadata(ctx, metadata))


def revision(engine: Engine, message: str) -> None:
    """Autogenerate a new migration from the ORM (a developer tool; review the file)."""
    _with_connection(engine, command.revision, message, True)
