"""`tipforce contexts readapt`: rebuild a version's contexts onto another from stored trials."""

from __future__ import annotations

from typing import Any

import typer

from registry.cli.common import (
    BY_OPTION,
    CONTEXT_OPTION,
    JSON_OPTION,
    SURFACE_OPTION,
    TOOL_OPTION,
    check_context,
    handle_errors,
    key_columns,
    parse_context,
    print_json,
    print_table,
    who,
)
from registry.cli.contexts import contexts_app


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
    ctx: typer.Context,
    source: str = typer.Option(..., "--from", help="Version whose contexts to rebuild."),
    target: str = typer.Option(..., "--to", help="Version to rebuild them for."),
    adapt: str | None = typer.Option(
        None, "--adapt", help="Another adapter, module:function taking an AdaptRequest and "
                              "returning an AdaptOutcome (default: the project's gated "
                              "adapter, runtime.adapt.adapt_context)."),
    context: list[str] | None = CONTEXT_OPTION,
    surface: str | None = SURFACE_OPTION, tool: str | None = TOOL_OPTION,
    dry_run: bool = typer.Option(False, "--dry-run", help="Only list what would be rebuilt."),
    by: str | None = BY_OPTION, as_json: bool = JSON_OPTION,
) -> None:
    """Rebuild every context of one version onto another from the stored support trials.

    With --context only the contexts with those labels are rebuilt.
    """
    from registry.cli.common import open_database, open_store
    from registry.contexts.flows import readapt_plan
    from registry.errors import InvalidError
    from registry.models.service import resolve_model
    from registry.plugins import lent_adapter
    from registry.services import Registry

    labels = parse_context(context, surface=surface, tool=tool)
    db = open_database()
    try:
        with db.read() as session:
            src = resolve_model(session=session, ref=source)
            dst = resolve_model(session=session, ref=target)
        check_context(labels, src.signals, partial=True)
        if dry_run:
            plan = readapt_plan(db=db, model_version_id=src.id, labels=labels)
            if as_json:
                print_json(plan)
                return
            columns, key = key_columns(plan)
            print_table(f"Re-adapt plan {src.ref} → {dst.ref}",
                        [*columns, "rev", "trials", "missing", "ready"],
                        [(*key(i), i.revision, len(i.trials), len(i.missing_digests),
                          "yes" if i.ready else "no") for i in plan])
            return
        # --adapt, else the project's gated adapter the root command lent (registry.plugins)
        adapter: Any = _load_adapt(adapt) if adapt is not None else lent_adapter(ctx)
        if adapter is None:
            raise InvalidError("no adapter installed (run it as `tipforce contexts readapt`, "
                               "or pass --adapt module:function; --dry-run shows the plan)")
        results = Registry(db, open_store()).readapt(
            source_version_id=src.id, target_version_id=dst.id, adapter=adapter,
            created_by=who(by), labels=labels)
    finally:
        db.dispose()
    if as_json:
        print_json(results)
        return
    columns, key = key_columns(results)
    print_table(f"Re-adapted {src.ref} → {dst.ref}", [*columns, "status", "reason"],
                [(*key(r), r.status, r.reason) for r in results])
