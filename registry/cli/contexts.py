"""`tipforce contexts list|show|history|jobs|retire|export|import|revert|readapt`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from registry.cli.common import (
    BY_OPTION,
    JSON_OPTION,
    bank,
    handle_errors,
    print_json,
    print_table,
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


def _z(z: tuple[float, ...]) -> str:
    head = ", ".join(f"{v:.3f}" for v in z[:4])
    return f"[{head}{', …' if len(z) > 4 else ''}] ({len(z)})"


@contexts_app.command("list")
@handle_errors
def list_cmd(model: str | None = MODEL_OPTION,
             all_: bool = typer.Option(False, "--all", help="Include retired contexts."),
             as_json: bool = JSON_OPTION) -> None:
    """List contexts, of one model version or of all."""
    from registry.contexts.service import list_contexts
    from registry.models.service import resolve_model

    with bank() as session:
        version_id = resolve_model(session=session, ref=model).id if model else None
        contexts = list_contexts(session=session, model_version_id=version_id,
                                 include_retired=all_)
    if as_json:
        print_json(contexts)
        return
    print_table("Contexts", ["id", "model", "surface", "tool", "status", "rev", "source",
                             "rmse before→after", "CV RMSE (gate)", "z"], [
        (c.id, f"{c.model_name}@{c.model_version}", c.surface, c.tool, c.status,
         c.current_revision, c.current.source if c.current else "",
         f"{c.current.rmse_before}→{c.current.rmse_after}" if c.current else "",
         _cv(c.current.validation, "z+readout" if c.current.readout else "z")
         if c.current else "",
         _z(c.current.z) if c.current else "") for c in contexts])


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
        ("model", f"{ctx.model_name}@{ctx.model_version}"), ("surface", ctx.surface),
        ("tool", ctx.tool), ("status", ctx.status),
        ("current revision", cur.revision if cur else None),
        ("source", cur.source if cur else None), ("z", _z(cur.z) if cur else None),
        ("rmse before / after", f"{cur.rmse_before} / {cur.rmse_after}" if cur else None),
        ("cross-validated (gate)", _cv(cur.validation, "z+readout" if cur.readout else "z")
         if cur else None),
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
    print_table(f"History of context {context_id}", ["rev", "current", "source", "rmse before",
                                                     "rmse after", "trials", "when", "by"], [
        (r.revision, "*" if r.is_current else "", r.source, r.rmse_before, r.rmse_after,
         len(r.support_digests), when(r.created_at), r.created_by) for r in revisions])


@contexts_app.command("jobs")
@handle_errors
def jobs_cmd(state: str | None = typer.Option(
                 None, "--state", help="Only jobs in this state (e.g. rejected)."),
             limit: int = typer.Option(20, "--limit", min=1, max=1000),
             as_json: bool = JSON_OPTION) -> None:
    """List adaptation jobs with the gate's decision, figures and why."""
    from typing import get_args

    from registry.errors import InvalidError
    from registry.jobs.service import JobState, list_jobs

    states = get_args(JobState)
    if state is not None and state not in states:
        raise InvalidError(f"--state {state!r}: expected one of {', '.join(states)}",
                           state=state)
    with bank() as session:
        found = list_jobs(session=session, state=state, limit=limit)  # type: ignore[arg-type]
    if as_json:
        print_json(found)
        return
    rows, why = [], []
    for j in found:
        res = j.result or {}
        rows.append((j.id[:8], j.state, f"{j.surface}×{j.tool}", j.adaptation.k,
                     res.get("mode") or j.adaptation.mode,
                     _cv(res.get("validation"), res.get("mode")), res.get("revision") or ""))
        if res.get("reason") or j.error:
            why.append(f"{j.id[:8]} {j.state}: {res.get('reason') or j.error}")
    print_table("Adaptation jobs", ["job", "state", "regime", "K", "mode", "CV RMSE", "rev"],
                rows)
    for line in why:  # whole sentences, below the table so that nothing is cut
        typer.echo(line)


@contexts_app.command("retire")
@handle_errors
def retire_cmd(context_id: int = typer.Argument(..., help="Context id."),
               by: str | None = BY_OPTION) -> None:
    """Retire a context: kept with its history, no longer served."""
    from registry.contexts.service import retire_context

    with bank(write=True) as session:
        ctx = retire_context(session=session, context_id=context_id, retired_by=who(by))
    typer.echo(f"retired context {ctx.id} ({ctx.surface}, {ctx.tool})")


@contexts_app.command("export")
@handle_errors
def export_cmd(model: str = typer.Option(..., "--model", "-m", help="name[@VERSION|@ALIAS]."),
               output: Path | None = typer.Option(None, "--output", "-o",
                                                  help="File to write (default stdout)."),
               history: bool = typer.Option(False, "--history", help="Every revision."),
               all_: bool = typer.Option(False, "--all", help="Include retired contexts.")
               ) -> None:
    """Export a version's contexts as JSON."""
    from registry.contexts.transfer import export_contexts
    from registry.models.service import resolve_model

    with bank() as session:
        version = resolve_model(session=session, ref=model)
        doc = export_contexts(session=session, model_version_id=version.id, history=history,
                              include_retired=all_)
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
               by: str | None = BY_OPTION, as_json: bool = JSON_OPTION) -> None:
    """Import contexts exported from the same backbone; each becomes an imported revision."""
    from registry.contexts.transfer import import_contexts, parse_export

    doc = parse_export(file.read_bytes())
    with bank(write=True) as session:
        contexts = import_contexts(session=session, document=doc, created_by=who(by),
                                   target_ref=model)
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


def _load_adapt(spec: str) -> object:
    import importlib

    from registry.errors import InvalidError

    module_name, sep, attr = spec.partition(":")
    if not sep:
        raise InvalidError(f"--adapt {spec!r}: expected module:function")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise InvalidError(f"--adapt {spec!r}: cannot load it ({exc})") from exc


@contexts_app.command("readapt")
@handle_errors
def readapt_cmd(
    source: str = typer.Option(..., "--from", help="Version whose contexts to rebuild."),
    target: str = typer.Option(..., "--to", help="Version to rebuild them for."),
    adapt: str | None = typer.Option(
        None, "--adapt", help="Another adapter, module:function taking an AdaptRequest and "
                              "returning an AdaptOutcome (default: the project's gated "
                              "adapter, runtime.adapt.adapt_context)."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Only list what would be rebuilt."),
    by: str | None = BY_OPTION, as_json: bool = JSON_OPTION,
) -> None:
    """Rebuild every context of one version onto another from the stored support trials."""
    from registry.cli.common import open_database, open_store
    from registry.contexts.flows import default_adapter, readapt_plan, readapt_version
    from registry.errors import InvalidError
    from registry.models.service import resolve_model

    db = open_database()
    try:
        with db.read() as session:
            src = resolve_model(session=session, ref=source)
            dst = resolve_model(session=session, ref=target)
        if dry_run:
            plan = readapt_plan(db=db, model_version_id=src.id)
            if as_json:
                print_json(plan)
                return
            print_table(f"Re-adapt plan {src.ref} → {dst.ref}", ["surface", "tool", "rev",
                                                                 "trials", "missing", "ready"],
                        [(i.surface, i.tool, i.revision, len(i.trials), len(i.missing_digests),
                          "yes" if i.ready else "no") for i in plan])
            return
        # --adapt, else the project's gated adapter the app installed (flows.default_adapter)
        adapter: Any = _load_adapt(adapt) if adapt is not None else default_adapter()
        if adapter is None:
            raise InvalidError("no adapter installed (run it as `tipforce contexts readapt`, "
                               "or pass --adapt module:function; --dry-run shows the plan)")
        results = readapt_version(db=db, store=open_store(), source_version_id=src.id,
                                  target_version_id=dst.id, adapt=adapter,
                                  created_by=who(by))
    finally:
        db.dispose()
    if as_json:
        print_json(results)
        return
    print_table(f"Re-adapted {src.ref} → {dst.ref}", ["surface", "tool", "status", "reason"],
                [(r.surface, r.tool, r.status, r.reason) for r in results])
