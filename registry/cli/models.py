"""`tipforce models register|list|show|alias|history`."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from registry.cli.common import (
    BY_OPTION,
    JSON_OPTION,
    bank,
    handle_errors,
    open_store,
    print_json,
    print_table,
    when,
    who,
)

models_app = typer.Typer(help="Register backbone versions and move their aliases.",
                         no_args_is_help=True)


@models_app.command("register")
@handle_errors
def register_cmd(
    name: str = typer.Argument(..., help="Model name, e.g. tipforce-lstm."),
    onnx: Path = typer.Option(..., "--onnx", exists=True, dir_okay=False,
                              help="The exported ONNX graph."),
    meta: Path = typer.Option(..., "--meta", exists=True, dir_okay=False,
                              help="JSON metadata (architecture, window_t, normalisation, ...)."),
    artifact: list[str] = typer.Option([], "--artifact", help="Extra file as ROLE=PATH."),
    alias: str | None = typer.Option(None, "--alias", help="Point this alias at the version."),
    by: str | None = BY_OPTION,
    as_json: bool = JSON_OPTION,
) -> None:
    """Register a new version of a model from its ONNX file and metadata."""
    from pydantic import ValidationError

    from registry.cli.common import describe_validation_error
    from registry.errors import InvalidError
    from registry.models.aliases import set_alias
    from registry.models.entities import ModelMetadata
    from registry.models.service import register_model_version

    try:
        metadata = ModelMetadata.model_validate_json(meta.read_text())
    except ValidationError as exc:
        raise InvalidError(f"{meta}: invalid metadata: {describe_validation_error(exc)} "
                           "(fields: see registry.models.entities.ModelMetadata)") from exc
    files: dict[str, bytes | Path] = {"model": onnx}
    for spec in artifact:
        role, sep, path = spec.partition("=")
        if not sep or not Path(path).is_file():
            raise InvalidError(f"--artifact {spec!r}: expected ROLE=PATH of an existing file")
        files[role] = Path(path)
    with bank(write=True) as session:
        version = register_model_version(session=session, store=open_store(), name=name,
                                         artifacts=files, metadata=metadata,
                                         created_by=who(by))
        if alias:
            set_alias(session=session, name=name, alias=alias, version=version.version,
                      moved_by=who(by), note="set at registration")
    if as_json:
        print_json(version)
    else:
        typer.echo(f"registered {version.ref} (onnx sha256 {version.artifact().sha256})"
                   + (f", alias {alias}" if alias else ""))


@models_app.command("list")
@handle_errors
def list_cmd(name: str | None = typer.Argument(None, help="List this model's versions."),
             as_json: bool = JSON_OPTION) -> None:
    """List models, or the versions of one model."""
    from registry.models.service import list_models, list_versions

    with bank() as session:
        if name is None:
            models = list_models(session=session)
            if as_json:
                print_json(models)
                return
            print_table("Models", ["name", "latest", "aliases", "created"], [
                (m.name, m.latest_version,
                 ", ".join(f"{a}→{v}" for a, v in m.aliases.items()), when(m.created_at))
                for m in models])
            return
        versions = list_versions(session=session, name=name)
    if as_json:
        print_json(versions)
        return
    print_table(f"Versions of {name}", ["version", "status", "arch", "T", "d_z", "aliases",
                                        "created", "by"], [
        (v.version, v.status, v.architecture, v.window_t, v.d_z, ", ".join(v.aliases),
         when(v.created_at), v.created_by) for v in versions])


@models_app.command("show")
@handle_errors
def show_cmd(ref: str = typer.Argument(..., help="name, name@VERSION or name@ALIAS."),
             as_json: bool = JSON_OPTION) -> None:
    """Show one version's metadata and artifacts."""
    from registry.models.service import resolve_model

    with bank() as session:
        version = resolve_model(session=session, ref=ref)
    if as_json:
        print_json(version)
        return
    print_table(version.ref, ["field", "value"], [
        ("status", version.status), ("architecture", version.architecture),
        ("config", json.dumps(version.config)), ("window T", version.window_t),
        ("sample rate [Hz]", version.sample_rate_hz), ("d_z", version.d_z),
        ("features", ", ".join(f"{f.name} [{f.unit}]" for f in version.features)),
        ("FSR calibration", ", ".join(f"{c:.4g}" for c in version.fsr_calibration.coeffs)),
        ("data digest", version.data_digest), ("metrics", json.dumps(version.metrics)),
        ("aliases", ", ".join(version.aliases)),
        *((f"artifact {a.role}", f"{a.filename} {a.size_bytes} B sha256 {a.sha256}")
          for a in version.artifacts),
        ("created", f"{when(version.created_at)} by {version.created_by}"),
    ])


@models_app.command("alias")
@handle_errors
def alias_cmd(
    name: str = typer.Argument(..., help="Model name."),
    alias: str = typer.Argument(..., help="Alias, e.g. production."),
    version: int | None = typer.Argument(None, help="Version to point at."),
    rollback: bool = typer.Option(False, "--rollback", help="Move back to the previous one."),
    delete: bool = typer.Option(False, "--delete", help="Remove the alias."),
    note: str = typer.Option("", "--note", help="Why (kept in the history)."),
    by: str | None = BY_OPTION,
    as_json: bool = JSON_OPTION,
) -> None:
    """Point an alias at a version, roll it back, or delete it; every move is recorded."""
    from registry.errors import InvalidError
    from registry.models.aliases import delete_alias, rollback_alias, set_alias

    if sum((version is not None, rollback, delete)) != 1:
        raise InvalidError("give exactly one of VERSION, --rollback or --delete")
    with bank(write=True) as session:
        if rollback:
            event = rollback_alias(session=session, name=name, alias=alias, moved_by=who(by),
                                   note=note)
        elif delete:
            event = delete_alias(session=session, name=name, alias=alias, moved_by=who(by),
                                 note=note)
        else:
            assert version is not None
            event = set_alias(session=session, name=name, alias=alias, version=version,
                              moved_by=who(by), note=note)
    if as_json:
        print_json(event)
    else:
        typer.echo(f"{name}@{alias}: {event.from_version or '-'} → {event.to_version or '-'}"
                   f" ({event.action})")


@models_app.command("history")
@handle_errors
def history_cmd(name: str = typer.Argument(..., help="Model name."),
                alias: str | None = typer.Option(None, "--alias", help="Only this alias."),
                as_json: bool = JSON_OPTION) -> None:
    """Show every move of a model's aliases: who, when, from, to."""
    from registry.models.aliases import alias_history

    with bank() as session:
        events = alias_history(session=session, name=name, alias=alias)
    if as_json:
        print_json(events)
        return
    print_table(f"Alias history of {name}", ["when", "alias", "action", "from", "to", "by",
                                             "note"], [
        (when(e.moved_at), e.alias, e.action, e.from_version, e.to_version, e.moved_by, e.note)
        for e in events])


@models_app.command("status")
@handle_errors
def status_cmd(name: str = typer.Argument(..., help="Model name."),
               version: int = typer.Argument(..., help="Version number."),
               status: str = typer.Argument(..., help="ready or archived."),
               as_json: bool = JSON_OPTION) -> None:
    """Archive a version (no longer 'latest') or make it ready again."""
    from registry.errors import InvalidError
    from registry.models.service import set_version_status

    if status not in ("ready", "archived"):
        raise InvalidError(f"unknown status {status!r}; expected ready or archived")
    with bank(write=True) as session:
        v = set_version_status(session=session, name=name, version=version,
                               status=status)  # type: ignore[arg-type]
    if as_json:
        print_json(v)
    else:
        typer.echo(f"{v.ref} is {v.status}")
