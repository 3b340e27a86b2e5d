"""`tipforce db upgrade|downgrade|current`: Alembic migrations of the configured database."""

from __future__ import annotations

import typer

from registry.cli.common import handle_errors, open_database

db_app = typer.Typer(help="Create and migrate the registry database.", no_args_is_help=True)


@db_app.command("upgrade")
@handle_errors
def upgrade(revision: str = typer.Argument("head", help="Target revision (default head).")
            ) -> None:
    """Upgrade the database schema (creates it when empty)."""
    from registry import migrate

    db = open_database(check_schema=False)
    try:
        migrate.upgrade(db.engine, revision)
        typer.echo(f"database at {migrate.current_revision(db.engine) or 'base'}")
    finally:
        db.dispose()


@db_app.command("downgrade")
@handle_errors
def downgrade(revision: str = typer.Argument(..., help="Target revision, e.g. -1 or base.")
              ) -> None:
    """Downgrade the database schema (`base` drops every registry table)."""
    from registry import migrate

    db = open_database(check_schema=False)
    try:
        migrate.downgrade(db.engine, revision)
        typer.echo(f"database at {migrate.current_revision(db.engine) or 'base'}")
    finally:
        db.dispose()


@db_app.command("current")
@handle_errors
def current() -> None:
    """Print the database URL, its revision, and the latest revision available."""
    from registry import migrate

    db = open_database(check_schema=False)
    try:
        url = db.engine.url.render_as_string(hide_password=True)
        cur, head = migrate.current_revision(db.engine), migrate.head_revision(db.engine)
        state = "up to date" if cur == head else "needs `tipforce db upgrade`"
        typer.echo(f"{url}\ncurrent: {cur or 'base (empty)'}\nhead:    {head} ({state})")
    finally:
        db.dispose()
