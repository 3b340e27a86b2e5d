"""Functions run in child processes by the concurrency tests (importable, picklable)."""

from __future__ import annotations

from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision
from registry.db import Database, make_engine


def add_revisions(url: str, schema: str | None, model_version_id: int, n: int,
                  worker: int) -> list[int]:
    """Add n revisions of the same context from a fresh process; return their numbers."""
    options = f"-csearch_path={schema} -csynchronous_commit=off"
    kwargs = {"connect_args": {"options": options}} if schema else {}
    db = Database(make_engine(url, **kwargs))  # type: ignore[arg-type]
    numbers = []
    try:
        for i in range(n):
            with db.write() as session:
                ctx = add_revision(
                    session=session, model_version_id=model_version_id, surface="steel",
                    tool="soft", new=NewRevision(z=(float(worker), float(i), 0.0, 0.0)),
                    created_by=f"proc-{worker}")
                assert ctx.current is not None
                numbers.append(ctx.current.revision)
    finally:
        db.dispose()
    return numbers


def fake_adapt(request: object) -> object:
    """An adapt function for the CLI test: z = 0.5 of the right length, RMSE 10 → 2."""
    from registry.contexts.flows import AdaptOutcome, AdaptRequest

    assert isinstance(request, AdaptRequest)
    assert request.trials, "re-adapt passes the stored support trials"
    return AdaptOutcome(z=(0.5,) * request.version.d_z, rmse_before=10.0, rmse_after=2.0)
