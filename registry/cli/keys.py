"""`tipforce keys create|list|revoke`: API keys for the service."""

from __future__ import annotations

import typer

from registry.cli.common import (
    BY_OPTION,
    JSON_OPTION,
    handle_errors,
    open_registry,
    print_json,
    print_table,
    when,
    who,
)

keys_app = typer.Typer(help="Manage the service's API keys.", no_args_is_help=True)


@keys_app.command("create")
@handle_errors
def create(
    name: str = typer.Option(..., "--name", help="Who or what will use the key."),
    scope: list[str] = typer.Option(["read"], "--scope", help="read, write or admin (repeat)."),
    by: str | None = BY_OPTION,
    as_json: bool = JSON_OPTION,
) -> None:
    """Create a key and print its token once (it is stored only as a hash)."""
    with open_registry() as registry:
        key, token = registry.create_api_key(name=name, scopes=scope, created_by=who(by))
    if as_json:
        print_json({"key": key, "token": token})
    else:
        typer.echo(f"created key {key.id} ({key.name}, scopes {', '.join(key.scopes)})")
        typer.echo(f"token (shown once, keep it secret): {token}")


@keys_app.command("list")
@handle_errors
def list_(as_json: bool = JSON_OPTION) -> None:
    """List keys (never their tokens)."""
    with open_registry() as registry:
        keys = registry.list_api_keys()
    if as_json:
        print_json(keys)
        return
    print_table("API keys", ["id", "name", "scopes", "created", "by", "revoked"],
                [(k.id, k.name, ",".join(k.scopes), when(k.created_at), k.created_by,
                  when(k.revoked_at)) for k in keys])


@keys_app.command("revoke")
@handle_errors
def revoke(key_id: str = typer.Argument(..., help="The key id (from `keys list`)."),
           as_json: bool = JSON_OPTION) -> None:
    """Revoke a key; its token stops working at once."""
    with open_registry() as registry:
        key = registry.revoke_api_key(key_id)
    if as_json:
        print_json(key)
    else:
        typer.echo(f"revoked key {key.id} ({key.name})")
