"""`tipforce models register|list|show|alias|history`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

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
from registry.plugins import lent_adapter

if TYPE_CHECKING:
    from registry.services import ModelVersion, Registry

models_app = typer.Typer(help="Register backbone versions and move their aliases.",
                         no_args_is_help=True)


@models_app.command("register")
@handle_errors
def register_cmd(
    name: str = typer.Argument(..., help="Model name, e.g. tipforce-lstm."),
    export_dir: Path | None = typer.Argument(
        None, exists=True, file_okay=False,
        help="The folder `tipforce export --out DIR` wrote (artifacts.json, the ONNX graphs, "
             "film_head.npz): registered exactly as the server's upload does, so it serves."),
    meta: Path | None = typer.Option(
        None, "--meta", exists=True, dir_okay=False,
        help="JSON object. With EXPORT_DIR: registration fields as the upload's `metadata` "
             "(data_digest, fsr_coeffs, description, metrics, ...). With --onnx: the full "
             "metadata (architecture, window_t, normalisation, ...)."),
    data_digest: str | None = typer.Option(
        None, "--data-digest", help="sha256 of the training data (default: the exporter's)."),
    description: str | None = typer.Option(None, "--description", help="Free text."),
    onnx: Path | None = typer.Option(
        None, "--onnx", exists=True, dir_okay=False,
        help="A bare ONNX graph instead of EXPORT_DIR: stored and listed, but the server "
             "cannot serve it (it needs the whole artifact set)."),
    artifact: list[str] = typer.Option([], "--artifact",
                                       help="With --onnx: extra file as ROLE=PATH."),
    alias: str | None = typer.Option(None, "--alias", help="Point this alias at the version."),
    by: str | None = BY_OPTION,
    as_json: bool = JSON_OPTION,
) -> None:
    """Register a new version of a model from an exported folder (or a bare graph)."""
    from registry.errors import InvalidError

    if (export_dir is None) == (onnx is None):
        raise InvalidError("give the exported folder (EXPORT_DIR) or --onnx with --meta, "
                           "not both and not neither")
    with open_registry() as registry:
        if export_dir is not None:
            from registry.services import Bundle

            fields = _registration_fields(meta, data_digest=data_digest,
                                          description=description)
            version = registry.register_version(name=name, bundle=Bundle.from_dir(export_dir),
                                                metadata=fields, alias=alias,
                                                created_by=who(by))
        else:
            assert onnx is not None
            version = _register_bare_graph(registry, name, onnx, meta, artifact, alias,
                                           who(by), description)
    if as_json:
        print_json(version)
    else:
        typer.echo(f"registered {version.ref} (onnx sha256 {version.artifact().sha256})"
                   + (f", alias {alias}" if alias else ""))
        if onnx is not None:
            typer.secho("note: a bare graph is stored but not servable; register the folder "
                        "`tipforce export` wrote to serve a version", fg="yellow", err=True)


def _registration_fields(meta: Path | None, *, data_digest: str | None,
                         description: str | None) -> dict[str, Any]:
    """Return the upload-style registration fields from ``--meta`` and the options."""
    from registry.errors import InvalidError

    fields: dict[str, Any] = {}
    if meta is not None:
        try:
            loaded = json.loads(meta.read_text())
        except ValueError as exc:
            raise InvalidError(f"{meta}: not JSON: {exc}", path=str(meta)) from exc
        if not isinstance(loaded, dict):
            raise InvalidError(f"{meta}: expected a JSON object, got {type(loaded).__name__}",
                               path=str(meta))
        fields.update(loaded)
    if data_digest is not None:
        fields["data_digest"] = data_digest
    if description is not None:
        fields["description"] = description
    return fields


def _register_bare_graph(registry: Registry, name: str, onnx: Path, meta: Path | None,
                         artifact: list[str], alias: str | None, by: str,
                         description: str | None) -> ModelVersion:
    """Register one ONNX graph with hand-written metadata (kept for non-FiLM graphs)."""
    from pydantic import ValidationError

    from registry.cli.common import describe_validation_error
    from registry.errors import InvalidError
    from registry.services import ModelMetadata

    if meta is None:
        raise InvalidError("--onnx needs --meta with the version's metadata (fields: see "
                           "registry.models.entities.ModelMetadata)")
    try:
        metadata = ModelMetadata.model_validate_json(meta.read_text())
    except ValidationError as exc:
        raise InvalidError(f"{meta}: invalid metadata: {describe_validation_error(exc)} "
                           "(fields: see registry.models.entities.ModelMetadata)") from exc
    if description is not None:
        metadata = metadata.model_copy(update={"description": description})
    files: dict[str, bytes | Path] = {"model": onnx}
    for spec in artifact:
        role, sep, path = spec.partition("=")
        if not sep or not Path(path).is_file():
            raise InvalidError(f"--artifact {spec!r}: expected ROLE=PATH of an existing file")
        files[role] = Path(path)
    return registry.register_graph(name=name, artifacts=files, metadata=metadata,
                                   alias=alias, created_by=by)


@models_app.command("list")
@handle_errors
def list_cmd(name: str | None = typer.Argument(None, help="List this model's versions."),
             as_json: bool = JSON_OPTION) -> None:
    """List models, or the versions of one model."""
    with open_registry() as registry:
        if name is None:
            models = registry.list_models()
            if as_json:
                print_json(models)
                return
            print_table("Models", ["name", "latest", "aliases", "created"], [
                (m.name, m.latest_version,
                 ", ".join(f"{a}→{v}" for a, v in m.aliases.items()), when(m.created_at))
                for m in models])
            return
        versions = registry.list_versions(name)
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
    with open_registry() as registry:
        version = registry.resolve_model(ref)
    if as_json:
        print_json(version)
        return
    print_table(version.ref, ["field", "value"], [
        ("status", version.status), ("architecture", version.architecture),
        ("config", json.dumps(version.config)), ("window T", version.window_t),
        ("sample rate [Hz]", version.sample_rate_hz), ("d_z", version.d_z),
        ("signal schema", f"{version.signals.name} (label {version.signals.label.name} "
                          f"[{version.signals.label.unit}]; contexts named by "
                          f"{', '.join(version.signals.context_labels)})"),
        ("base context", ", ".join(f"{k}={v}" for k, v in version.base_context.items())),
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
    ctx: typer.Context,
    name: str = typer.Argument(..., help="Model name."),
    alias: str = typer.Argument(..., help="Alias, e.g. production."),
    version: int | None = typer.Argument(None, help="Version to point at."),
    rollback: bool = typer.Option(False, "--rollback", help="Move back to the previous one."),
    delete: bool = typer.Option(False, "--delete", help="Remove the alias."),
    readapt: bool = typer.Option(
        False, "--readapt", help="First re-adapt onto VERSION the contexts it lacks."),
    force: bool = typer.Option(
        False, "--force", help="Move even if contexts are lost (served with z₀ then)."),
    note: str = typer.Option("", "--note", help="Why (kept in the history)."),
    by: str | None = BY_OPTION,
    as_json: bool = JSON_OPTION,
) -> None:
    """Point an alias at a version, roll it back, or delete it; every move is recorded.

    A move to a version that lacks contexts the alias's version serves is refused, with
    their keys, unless --readapt rebuilds them first (from their stored support trials,
    through the gated adapter) or --force moves it anyway.
    """
    from registry.errors import InvalidError

    if sum((version is not None, rollback, delete)) != 1:
        raise InvalidError("give exactly one of VERSION, --rollback or --delete")
    if readapt and version is None:
        raise InvalidError("--readapt goes with a VERSION")
    results: list[Any] = []
    with open_registry() as registry:
        if rollback:
            event = registry.rollback_alias(name=name, alias=alias, moved_by=who(by),
                                            note=note, force=force)
        elif delete:
            event = registry.delete_alias(name=name, alias=alias, moved_by=who(by), note=note)
        elif readapt:
            assert version is not None
            event, results = registry.promote(name=name, alias=alias, version=version,
                                              moved_by=who(by), note=note, force=force,
                                              adapt=lent_adapter(ctx))
        else:
            assert version is not None
            event = registry.set_alias(name=name, alias=alias, version=version,
                                       moved_by=who(by), note=note, force=force)
    if as_json:
        print_json({"event": event, "readapted": results} if readapt else event)
        return
    for r in results:
        typer.echo(f"re-adapt {r.context_key}: {r.status}" + (f" ({r.reason})" if r.reason
                                                              else ""))
    typer.echo(f"{name}@{alias}: {event.from_version or '-'} → {event.to_version or '-'}"
               f" ({event.action})")


@models_app.command("history")
@handle_errors
def history_cmd(name: str = typer.Argument(..., help="Model name."),
                alias: str | None = typer.Option(None, "--alias", help="Only this alias."),
                as_json: bool = JSON_OPTION) -> None:
    """Show every move of a model's aliases: who, when, from, to."""
    with open_registry() as registry:
        events = registry.alias_history(name, alias)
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

    if status not in ("ready", "archived"):
        raise InvalidError(f"unknown status {status!r}; expected ready or archived")
    with open_registry() as registry:
        v = registry.set_version_status(name=name, version=version,
                                        status=status)  # type: ignore[arg-type]
    if as_json:
        print_json(v)
    else:
        typer.echo(f"{v.ref} is {v.status}")
