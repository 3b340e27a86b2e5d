"""`tipforce models delete|tag`: delete a version, tag it (as MLflow's registry does)."""

from __future__ import annotations

import typer

from registry.cli.common import (
    BY_OPTION,
    JSON_OPTION,
    handle_errors,
    open_registry,
    print_json,
    print_table,
    tag_value,
    who,
)
from registry.cli.models import models_app


@models_app.command("delete")
@handle_errors
def delete_cmd(name: str = typer.Argument(..., help="Model name."),
               version: int = typer.Argument(..., help="Version number."),
               note: str = typer.Option("", "--note", help="Why (kept in the record)."),
               by: str | None = BY_OPTION, as_json: bool = JSON_OPTION) -> None:
    """Delete a version with its contexts and jobs (refused while an alias points at it)."""
    with open_registry() as registry:
        done = registry.delete_version(name=name, version=version, deleted_by=who(by),
                                       note=note)
    if as_json:
        print_json(done)
    else:
        typer.echo(f"deleted {name}@{version} with {done.contexts} context(s) and "
                   f"{done.jobs} job(s); version numbers are not reused")


@models_app.command("tag")
@handle_errors
def tag_cmd(name: str = typer.Argument(..., help="Model name."),
            version: int = typer.Argument(..., help="Version number."),
            key: str = typer.Argument(..., help="Tag key, e.g. validated_by."),
            value: str | None = typer.Argument(None, help="Value (omit with --delete)."),
            delete: bool = typer.Option(False, "--delete", help="Remove the tag."),
            by: str | None = BY_OPTION, as_json: bool = JSON_OPTION) -> None:
    """Set (or with --delete remove) a tag on a version; print its tags."""
    value = tag_value(value, delete)
    with open_registry() as registry:
        if value is None:
            tags = registry.delete_version_tag(name=name, version=version, key=key)
        else:
            tags = registry.set_version_tag(name=name, version=version, key=key,
                                            value=value, set_by=who(by))
    if as_json:
        print_json(tags)
    else:
        print_table(f"Tags of {name}@{version}", ["key", "value"], sorted(tags.items()))
