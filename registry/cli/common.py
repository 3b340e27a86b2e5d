"""Helpers shared by the registry's commands: opening the bank, output, errors."""

from __future__ import annotations

import functools
import getpass
import json
import logging
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, ParamSpec, TypeVar

import typer

if TYPE_CHECKING:
    from registry.artifacts import LocalArtifactStore
    from registry.db import Database
    from registry.services import Registry
    from signals.schema import SignalSchema

# Alembic logs every plugin it loads at INFO; the commands print their own outcome.
logging.getLogger("alembic").setLevel(logging.WARNING)

P = ParamSpec("P")
R = TypeVar("R")

JSON_OPTION = typer.Option(False, "--json", help="Print JSON for scripts instead of a table.")
BY_OPTION = typer.Option(None, "--by", help="Who does this (default: the login name).")
CONTEXT_OPTION = typer.Option(
    None, "--context", metavar="LABEL=VALUE",
    help="A context label, e.g. instrument=Tool_4 (repeat it, or join pairs with commas).")
SURFACE_OPTION = typer.Option(None, "--surface", help="Swab contexts: --context surface=VALUE.")
TOOL_OPTION = typer.Option(None, "--tool", help="Swab contexts: --context tool=VALUE.")
SWAB_LABELS = ("surface", "tool")


def who(by: str | None) -> str:
    """Return the actor name to record."""
    return by or getpass.getuser()


def open_database(*, check_schema: bool = True) -> Database:
    """Open the configured database; refuse one that is not migrated to the latest revision."""
    import sqlalchemy as sa

    from registry import migrate
    from registry.config import RegistryConfig
    from registry.db import Database
    from registry.errors import ConflictError

    db = Database.from_url(RegistryConfig.from_env().database_url)
    if check_schema and not sa.inspect(db.engine).get_table_names():
        # A database with no tables at all (the embedded default's first use) is created at
        # the latest revision; one at an older revision is still left to `tipforce db upgrade`.
        migrate.upgrade(db.engine)
        typer.echo(f"created the database {db.engine.url.render_as_string(hide_password=True)} "
                   f"at revision {migrate.head_revision(db.engine)}", err=True)
    if check_schema and not migrate.is_up_to_date(db.engine):
        current = migrate.current_revision(db.engine) or "empty"
        db.dispose()
        raise ConflictError(
            f"the database {db.engine.url.render_as_string(hide_password=True)} is at revision "
            f"{current}, not {migrate.head_revision(db.engine)}; run `tipforce db upgrade`")
    return db


def open_store() -> LocalArtifactStore:
    """Open the configured artifact store."""
    from registry.artifacts import LocalArtifactStore
    from registry.config import RegistryConfig

    return LocalArtifactStore(RegistryConfig.from_env().artifacts_dir)


@contextmanager
def bank(write: bool = False) -> Iterator[Any]:
    """Yield a session of the configured bank (committed at the end when ``write``)."""
    db = open_database()
    try:
        with db.write() if write else db.read() as session:
            yield session
    finally:
        db.dispose()


@contextmanager
def open_registry() -> Iterator[Registry]:
    """Yield the configured registry; each of its methods commits its own transaction."""
    from registry.services import Registry

    db = open_database()
    try:
        yield Registry(db, open_store())
    finally:
        db.dispose()


def handle_errors(func: Callable[P, R]) -> Callable[P, R]:
    """Turn registry errors into one red line on stderr and exit status 1."""

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        from registry.errors import RegistryError

        try:
            return func(*args, **kwargs)
        except RegistryError as exc:
            from rich.console import Console
            from rich.markup import escape

            Console(stderr=True).print(
                f"[red]error[/red] {escape(f'[{exc.code}]')} {escape(exc.message)}",
                highlight=False, soft_wrap=True)
            raise typer.Exit(1) from exc

    return wrapper


def to_jsonable(obj: Any) -> Any:
    """Return pydantic entities (or lists/dicts of them) as plain JSON-ready values."""
    from pydantic import BaseModel

    if isinstance(obj, BaseModel):
        return obj.model_dump(mode="json")
    if isinstance(obj, dict):
        return {k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    return obj


def print_json(obj: Any) -> None:
    """Write an object as indented JSON to stdout."""
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=2, sort_keys=True) + "\n")


def print_table(title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]],
                caption: str | None = None) -> None:
    """Print a rich table for people (``caption``: a note below it, wrapped to the width)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=escape(title), caption=escape(caption) if caption else None)
    for col in columns:
        # fold: a long value (a digest, a reason) wraps in its cell instead of being cut
        table.add_column(col, overflow="fold")
    for row in rows:
        # Escape: units like "[rad]" would otherwise be read as rich markup and vanish.
        table.add_row(*("" if v is None else escape(str(v)) for v in row))
    Console().print(table)


def echo_wrapped(text: str, indent: str = "  ") -> None:
    """Print a sentence whole, wrapped to the terminal's width (later lines indented)."""
    import shutil
    import textwrap

    width = shutil.get_terminal_size((80, 24)).columns
    typer.echo(textwrap.fill(text, width=max(40, width), subsequent_indent=indent,
                             break_on_hyphens=False))


def when(value: Any) -> str:
    """Return a timestamp as a short UTC string."""
    return value.strftime("%Y-%m-%d %H:%M:%S") if value is not None else ""


def describe_validation_error(exc: Any) -> str:
    """Return a pydantic ValidationError as one line per problem: ``field: message``."""
    return "; ".join(f"{'.'.join(str(p) for p in err['loc']) or 'document'}: {err['msg']}"
                     for err in exc.errors())


def parse_context(pairs: Sequence[str] | None, *, surface: str | None = None,
                  tool: str | None = None) -> dict[str, str] | None:
    """Return ``--context`` pairs (with ``--surface``/``--tool``) as labels; exit 2 if malformed."""
    out: dict[str, str] = {}
    for text in pairs or ():
        for part in text.split(","):
            name, sep, value = (s.strip() for s in part.partition("="))
            if not sep or not name or not value:
                raise typer.BadParameter(f"{part.strip()!r} is not LABEL=VALUE",
                                         param_hint="'--context'")
            if out.get(name, value) != value:
                raise typer.BadParameter(f"label {name!r} given twice ({out[name]!r} and "
                                         f"{value!r})", param_hint="'--context'")
            out[name] = value
    for name, given in zip(SWAB_LABELS, (surface, tool), strict=True):
        if given is None:
            continue
        if out.get(name, given) != given:
            raise typer.BadParameter(f"{given!r} disagrees with --context {name}={out[name]}",
                                     param_hint=f"'--{name}'")
        out[name] = given
    return out or None


def check_context(labels: Mapping[str, str] | None, schema: SignalSchema | None = None, *,
                  partial: bool = False) -> None:
    """Exit 2 naming the label unless ``labels`` fit the schema (or, without one, parse).

    ``partial``: a filter, which may give only some of the schema's labels.
    """
    from signals.schema import LABEL_NAME_RE, SchemaError, check_label_value

    if not labels:
        return
    try:
        if schema is not None and not partial:
            schema.context(labels, what="--context")
            return
        for name, value in labels.items():
            if schema is not None and name not in schema.context_labels:
                raise SchemaError(f"--context: undeclared label {name!r}; schema "
                                  f"{schema.name!r} names a regime by "
                                  f"{list(schema.context_labels)}", field=name)
            if not LABEL_NAME_RE.match(name):
                raise SchemaError(f"--context: invalid label name {name!r}", field=name)
            check_label_value(name, value)
    except SchemaError as exc:
        raise typer.BadParameter(str(exc), param_hint="'--context'") from exc


def is_swab(labels: Mapping[str, str]) -> bool:
    """Return whether a context is named by the swab's surface and tool."""
    return tuple(labels) == SWAB_LABELS


def key_columns(items: Sequence[Any]) -> tuple[list[str], Callable[[Any], tuple[str, ...]]]:
    """Return the columns naming each item's context and a getter of their values.

    Items have ``labels`` and ``context_key``. Items of one schema get a column per label
    (``surface``, ``tool`` for the swab); a mix of schemas gets one ``context`` column.
    """
    names = {tuple(i.labels) for i in items} or {SWAB_LABELS}
    if len(names) == 1:
        (labels,) = names
        return list(labels), lambda i: tuple(i.labels.values())
    return ["context"], lambda i: (i.context_key,)


def rmse(value: float | None) -> str:
    """Return an RMSE figure as a table shows it (one decimal; – when absent)."""
    return "–" if value is None else f"{value:.1f}"


def regime(labels: Mapping[str, str], key: str) -> str:
    """Return a context in a few characters: ``steel×soft`` for the swab, else its key."""
    return f"{labels['surface']}×{labels['tool']}" if is_swab(labels) else key


def label_text(labels: Mapping[str, str], key: str) -> str:
    """Return a context for a sentence: ``steel, soft`` for the swab, else its key."""
    return ", ".join(labels.values()) if is_swab(labels) else key


def tag_value(value: str | None, delete: bool) -> str | None:
    """Return a tag command's value (None: delete); refuse both or neither."""
    from registry.errors import InvalidError

    if delete == (value is not None):
        raise InvalidError("give a VALUE, or --delete without one")
    return value
