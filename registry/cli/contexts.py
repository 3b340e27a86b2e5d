"""`tipforce contexts list|show|history|jobs|retire|export|import|revert` (readapt: readapt.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from registry.cli.common import (
    BY_OPTION,
    CONTEXT_OPTION,
    JSON_OPTION,
    SURFACE_OPTION,
    TOOL_OPTION,
    bank,
    check_context,
    echo_wrapped,
    handle_errors,
    key_columns,
    label_text,
    parse_context,
    print_json,
    print_table,
    regime,
    rmse,
    when,
    who,
)

contexts_app = typer.Typer(help="Inspect, retire, export and import context vectors.",
                           no_args_is_help=True)
MODEL_OPTION = typer.Option(None, "--model", "-m", help="name, name@VERSION or name@ALIAS.")


def _cv(validation: dict[str, Any] | None, mode: str | None = None) -> str:
    """Return the gate's figures in a line: CV RMSE of z₀ → the fit (and vs current)."""
    if not validation:
        return ""
    m = mode or "z"
    new = validation.get(m)
    text = f"z₀ {validation['z0']:.1f} → {new:.1f} ({m})" if new is not None else \
        f"z₀ {validation['z0']:.1f}"
    if validation.get("current") is not None:
        text += f", current {validation['current']:.1f}"
    return text


def _figures(rev: Any) -> str:
    """Return a revision's before → after RMSE, cross-validated when the gate measured it."""
    if rev.validation:
        return _cv(rev.validation.to_json(), "z+readout" if rev.readout else "z") + " cv"
    return f"{rmse(rev.rmse_before)} → {rmse(rev.rmse_after)} in-sample"


def _z(z: tuple[float, ...]) -> str:
    head = ", ".join(f"{v:.3f}" for v in z[:4])
    return f"[{head}{', …' if len(z) > 4 else ''}] ({len(z)})"


@contexts_app.command("list")
@handle_errors
def list_cmd(model: str | None = MODEL_OPTION,
             all_: bool = typer.Option(False, "--all", help="Include retired contexts."),
             context: list[str] | None = CONTEXT_OPTION, surface: str | None = SURFACE_OPTION,
             tool: str | None = TOOL_OPTION, as_json: bool = JSON_OPTION) -> None:
    """List contexts, of one model version or of all (with --context: those with its labels)."""
    from registry.contexts.service import list_contexts
    from registry.models.service import resolve_model

    labels = parse_context(context, surface=surface, tool=tool)
    with bank() as session:
        version = resolve_model(session=session, ref=model) if model else None
        check_context(labels, version.signals if version else None, partial=True)
        contexts = list_contexts(session=session, model_version_id=version.id if version
                                 else None, include_retired=all_, labels=labels)
    if as_json:
        print_json(contexts)
        return
    columns, key = key_columns(contexts)
    # Fits 80 columns: the figures rounded, z only in `contexts show`.
    print_table("Contexts", ["id", "model", *columns, "rev", "source", "RMSE [ADC]"], [
        (c.id, f"{c.model_name}@{c.model_version}", *key(c),
         f"{c.current_revision}" + ("" if c.status == "active" else f" {c.status}"),
         c.current.source, _figures(c.current))
        for c in contexts], caption="RMSE on the support trials, z₀ → the fit: cv = the "
        "gate's leave-one-trial-out figures; in-sample when the revision has none")


@contexts_app.command("show")
@handle_errors
def show_cmd(context_id: int = typer.Argument(..., help="Context id."),
             as_json: bool = JSON_OPTION) -> None:
    """Show one context and its current revision."""
    from registry.contexts.service import get_context_by_id

    with bank() as session:
        ctx = get_context_by_id(session=session, context_id=context_id)
    if as_json:
        print_json(ctx)
        return
    cur = ctx.current
    print_table(f"Context {ctx.id}", ["field", "value"], [
        ("model", f"{ctx.model_name}@{ctx.model_version}"), *ctx.labels.items(),
        ("status", ctx.status),
        ("current revision", cur.revision if cur else None),
        ("source", cur.source if cur else None), ("z", _z(cur.z) if cur else None),
        ("RMSE before → after", _figures(cur) if cur else None),
        ("cross-validated (gate)", _cv(cur.validation.to_json() if cur.validation else None,
                                       "z+readout" if cur.readout else "z")),
        ("support trials", len(cur.support_digests) if cur else 0),
        ("created", f"{when(ctx.created_at)} by {ctx.created_by}"),
    ])


@contexts_app.command("history")
@handle_errors
def history_cmd(context_id: int = typer.Argument(..., help="Context id."),
                as_json: bool = JSON_OPTION) -> None:
    """Show every revision of a context."""
    from registry.contexts.service import context_history

    with bank() as session:
        revisions = context_history(session=session, context_id=context_id)
    if as_json:
        print_json(revisions)
        return
    print_table(f"History of context {context_id}", ["rev", "source", "RMSE [ADC]", "K",
                                                     "when", "by"], [
        (f"{r.revision}{' *' if r.is_current else ''}", r.source, _figures(r),
         len(r.support_digests), when(r.created_at), r.created_by) for r in revisions])


@contexts_app.command("jobs")
@handle_errors
def jobs_cmd(state: str | None = typer.Option(
                 None, "--state", help="Only jobs in this state (e.g. rejected)."),
             limit: int = typer.Option(20, "--limit", min=1, max=1000),
             model: str | None = MODEL_OPTION, context: list[str] | None = CONTEXT_OPTION,
             surface: str | None = SURFACE_OPTION, tool: str | None = TOOL_OPTION,
             as_json: bool = JSON_OPTION) -> None:
    """List adaptation jobs with the gate's decision, figures and why."""
    from typing import get_args

    from registry.errors import InvalidError
    from registry.jobs.service import JobState, list_jobs
    from registry.models.service import resolve_model

    states = get_args(JobState)
    if state is not None and state not in states:
        raise InvalidError(f"--state {state!r}: expected one of {', '.join(states)}",
                           state=state)
    labels = parse_context(context, surface=surface, tool=tool)
    with bank() as session:
        version = resolve_model(session=session, ref=model) if model else None
        check_context(labels, version.signals if version else None, partial=True)
        found = list_jobs(session=session, state=state, limit=limit,  # type: ignore[arg-type]
                          model_version_id=version.id if version else None, labels=labels)
    if as_json:
        print_json(found)
        return
    rows, why = [], []
    for j in found:
        res = j.result or {}
        rows.append((j.id[:8], j.state, regime(j.labels, j.context_key), j.adaptation.k,
                     res.get("mode") or j.adaptation.mode,
                     _cv(res.get("validation"), res.get("mode")), res.get("revision") or ""))
        if res.get("reason") or j.error:
            why.append(f"{j.id[:8]} {j.state}: {res.get('reason') or j.error}")
    print_table("Adaptation jobs", ["job", "state", "regime", "K", "mode", "CV RMSE", "rev"],
                rows)
    for line in why:  # whole sentences, below the table so that nothing is cut
        echo_wrapped(line)


@contexts_app.command("retire")
@handle_errors
def retire_cmd(context_id: int = typer.Argument(..., help="Context id."),
               by: str | None = BY_OPTION) -> None:
    """Retire a context: kept with its history, no longer served."""
    from registry.contexts.service import retire_context

    with bank(write=True) as session:
        ctx = retire_context(session=session, context_id=context_id, retired_by=who(by))
    typer.echo(f"retired context {ctx.id} ({label_text(ctx.labels, ctx.context_key)})")


@contexts_app.command("export")
@handle_errors
def export_cmd(model: str = typer.Option(..., "--model", "-m", help="name[@VERSION|@ALIAS]."),
               output: Path | None = typer.Option(None, "--output", "-o",
                                                  help="File to write (default stdout)."),
               history: bool = typer.Option(False, "--history", help="Every revision."),
               all_: bool = typer.Option(False, "--all", help="Include retired contexts."),
               context: list[str] | None = CONTEXT_OPTION,
               surface: str | None = SURFACE_OPTION, tool: str | None = TOOL_OPTION,
               ) -> None:
    """Export a version's contexts as JSON (with --context: those with its labels)."""
    from registry.contexts.transfer import export_contexts
    from registry.models.service import resolve_model

    labels = parse_context(context, surface=surface, tool=tool)
    with bank() as session:
        version = resolve_model(session=session, ref=model)
        check_context(labels, version.signals, partial=True)
        doc = export_contexts(session=session, model_version_id=version.id, history=history,
                              include_retired=all_, labels=labels)
    text = doc.model_dump_json(indent=2) + "\n"
    if output is None:
        typer.echo(text, nl=False)
    else:
        output.write_text(text)
        typer.echo(f"exported {len(doc.contexts)} context(s) of {version.ref} to {output}",
                   err=True)


@contexts_app.command("import")
@handle_errors
def import_cmd(file: Path = typer.Argument(..., exists=True, dir_okay=False),
               model: str | None = typer.Option(
                   None, "--model", "-m",
                   help="Target version (default: the exported one; must be the same ONNX)."),
               context: list[str] | None = CONTEXT_OPTION,
               surface: str | None = SURFACE_OPTION, tool: str | None = TOOL_OPTION,
               revive: bool = typer.Option(
                   False, "--revive", help="Also import onto contexts retired here (they are "
                   "served again); without it such an import is refused."),
               by: str | None = BY_OPTION, as_json: bool = JSON_OPTION) -> None:
    """Import contexts exported from the same backbone; each becomes an imported revision.

    With --context only the document's contexts with those labels are imported.
    """
    from registry.contexts.transfer import import_contexts, parse_export

    labels = parse_context(context, surface=surface, tool=tool)
    check_context(labels, partial=True)
    doc = parse_export(file.read_bytes())
    with bank(write=True) as session:
        contexts = import_contexts(session=session, document=doc, created_by=who(by),
                                   target_ref=model, labels=labels, revive=revive)
    if as_json:
        print_json(contexts)
    else:
        typer.echo(f"imported {len(contexts)} context(s)")


@contexts_app.command("revert")
@handle_errors
def revert_cmd(context_id: int = typer.Argument(..., help="Context id."),
               revision: int = typer.Argument(..., help="Earlier revision to make current."),
               by: str | None = BY_OPTION, as_json: bool = JSON_OPTION) -> None:
    """Make an earlier revision's z current again (recorded as a new revision)."""
    from registry.contexts.service import revert_context

    with bank(write=True) as session:
        ctx = revert_context(session=session, context_id=context_id, revision=revision,
                             reverted_by=who(by))
    if as_json:
        print_json(ctx)
    else:
        typer.echo(f"context {ctx.id}: revision {ctx.current_revision} now copies {revision}")


@contexts_app.command("tag")
@handle_errors
def tag_cmd(context_id: int = typer.Argument(..., help="Context id."),
            key: str = typer.Argument(..., help="Tag key, e.g. ticket."),
            value: str | None = typer.Argument(None, help="Value (omit with --delete)."),
            delete: bool = typer.Option(False, "--delete", help="Remove the tag."),
            by: str | None = BY_OPTION, as_json: bool = JSON_OPTION) -> None:
    """Set (or with --delete remove) a tag on a context; print its tags."""
    from registry.cli.common import open_registry, tag_value

    value = tag_value(value, delete)
    with open_registry() as registry:
        if value is None:
            ctx = registry.delete_context_tag(context_id=context_id, key=key)
        else:
            ctx = registry.set_context_tag(context_id=context_id, key=key, value=value,
                                           set_by=who(by))
    if as_json:
        print_json(ctx.tags)
    else:
        print_table(f"Tags of context {ctx.id}", ["key", "value"], sorted(ctx.tags.items()))
