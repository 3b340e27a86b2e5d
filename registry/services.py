"""The registry's service API: what the HTTP layer, the CLI and scripts call.

:class:`Registry` is the boundary the server talks to. Each of its methods is one unit of
work: it opens its own transaction (``Database.write()`` for changes, ``Database.read()``
otherwise), commits it, and only then tells the subscribers of its :class:`CommitHooks`
which areas changed (``"models"``, ``"contexts"``, ``"keys"``, ...), so caches are dropped
after the commit is durable and never by the caller by hand::

    registry = Registry(Database.from_url(url), LocalArtifactStore(artifacts_dir))
    registry.hooks.subscribe(lambda changed: cache.clear() if "models" in changed else None)
    version = registry.register_version(name="tipforce-lstm",
                                        bundle=Bundle.from_dir("export/"),
                                        alias="production", created_by="ann")
    ctx = registry.context_for_inference(model_version_id=version.id, surface="steel",
                                         tool="soft")

The session-level functions re-exported below (keyword-only, session first) are the
building blocks the methods compose; tests and multi-step flows use them inside one
``Database.write()``. Entities are frozen pydantic models; no ORM row leaves the package.
Errors derive from ``registry.errors.RegistryError`` and carry a ``code``.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import timedelta
from pathlib import Path
from typing import Any, Literal

from sqlalchemy.orm import Session

from registry.artifacts import ArtifactStore, LocalArtifactStore, sha256_bytes, sha256_file
from registry.base import check_key
from registry.config import (
    RegistryConfig,
    default_data_dir,
    default_database_url,
    normalise_url,
)
from registry.contexts.entities import Context, ContextRevision, NewRevision
from registry.contexts.flows import (
    AdaptFn,
    AdaptOutcome,
    AdaptRequest,
    ReadaptItem,
    ReadaptResult,
    readapt_plan,
    readapt_version,
)
from registry.contexts.service import (
    add_revision,
    context_for_inference,
    context_history,
    get_context,
    get_context_by_id,
    list_contexts,
    retire_context,
)
from registry.contexts.transfer import ContextExport, export_contexts, import_contexts, parse_export
from registry.db import Database, make_engine
from registry.jobs.flows import finish_adaptation
from registry.jobs.service import (
    AdaptationInputs,
    Job,
    JobState,
    TrialFile,
    cancel_job,
    claim_next_job,
    complete_job,
    enqueue_job,
    fail_job,
    get_job,
    heartbeat,
    latest_decisions,
    list_jobs,
    recover_stale_jobs,
)
from registry.keys.service import (
    ApiKey,
    Scope,
    create_api_key,
    list_api_keys,
    revoke_api_key,
    touch_api_key,
    verify_api_key,
)
from registry.models.aliases import alias_history, delete_alias, rollback_alias, set_alias
from registry.models.entities import (
    AliasEvent,
    ModelMetadata,
    ModelVersion,
    RegisteredModel,
    VersionStatus,
)
from registry.models.registration import (
    DEFAULT_ENCODING,
    HEAD_ROLE,
    NOMINAL_FSR_COEFFS,
    SPEC_ROLE,
    Bundle,
    files_by_role,
    metadata_from_spec,
    register_version,
)
from registry.models.service import (
    get_model_version,
    get_model_version_by_id,
    list_models,
    list_versions,
    parse_model_ref,
    register_model_version,
    resolve_model,
    set_version_status,
)
from registry.plugins import set_default_adapter
from registry.trials.service import (
    SupportTrial,
    find_support_trials,
    get_support_trial,
    list_support_trials,
    load_support_trial,
    store_support_trial,
)

__all__ = [
    "DEFAULT_ENCODING", "HEAD_ROLE", "NOMINAL_FSR_COEFFS", "SPEC_ROLE", "AdaptFn",
    "AdaptOutcome", "AdaptRequest", "AdaptationInputs", "AliasEvent", "ApiKey", "ArtifactStore",
    "Bundle", "CommitHooks", "Context", "ContextExport", "ContextRevision", "Database", "Job",
    "JobState", "LocalArtifactStore", "ModelMetadata", "ModelVersion", "NewRevision",
    "NewTrial", "ReadaptItem", "ReadaptResult", "RegisteredModel", "Registry", "RegistryConfig",
    "Scope", "SupportTrial", "Topic", "TrialFile", "VersionStatus", "add_revision",
    "alias_history", "cancel_job", "check_key", "claim_next_job", "complete_job",
    "context_for_inference", "context_history", "create_api_key", "default_data_dir",
    "default_database_url", "delete_alias", "enqueue_job", "export_contexts", "fail_job",
    "files_by_role", "find_support_trials", "finish_adaptation", "get_context",
    "get_context_by_id", "get_job", "get_model_version", "get_model_version_by_id",
    "get_support_trial", "heartbeat", "import_contexts", "list_api_keys", "list_contexts",
    "list_jobs", "list_models", "list_support_trials", "list_versions", "load_support_trial",
    "make_engine", "metadata_from_spec", "normalise_url", "parse_export", "parse_model_ref",
    "readapt_plan", "readapt_version", "recover_stale_jobs", "register_model_version",
    "register_version", "resolve_model", "retire_context", "revoke_api_key", "rollback_alias",
    "set_alias", "set_default_adapter", "set_version_status", "sha256_bytes", "sha256_file",
    "store_support_trial", "touch_api_key", "upgrade_database", "verify_api_key",
]

log = logging.getLogger(__name__)

#: The areas a unit of work can change; subscribers drop what they cached of them.
Topic = Literal["models", "contexts", "keys", "trials", "jobs"]
Listener = Callable[[frozenset[Topic]], None]


class CommitHooks:
    """Callbacks told, after a unit of work has committed, which areas it changed.

    Hand-written rather than SQLAlchemy's ``after_commit`` session event because the
    listener needs to know *what* changed, which the service that made the change knows
    and the session does not; it fires only when the ``with`` block of the write exits
    normally, i.e. after ``COMMIT`` returned.
    """

    def __init__(self) -> None:
        self._listeners: list[Listener] = []
        self._lock = threading.Lock()

    def subscribe(self, listener: Listener) -> None:
        """Call ``listener(changed_topics)`` after every committed change."""
        with self._lock:
            self._listeners.append(listener)

    def fire(self, topics: Iterable[Topic]) -> None:
        """Tell every listener; one failing listener neither hides the others nor the commit."""
        changed = frozenset(topics)
        if not changed:
            return
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            try:
                listener(changed)
            except Exception:  # the change is committed: report, never undo or re-raise
                log.exception("commit listener %r failed for %s", listener, sorted(changed))


@dataclass(frozen=True)
class NewTrial:
    """A checked support trial to store with its job (``Registry.enqueue_adaptation``)."""

    data: bytes
    filename: str
    n_rows: int | None = None
    meta: dict[str, Any] | None = None


def upgrade_database(url: str) -> None:
    """Migrate the database at ``url`` to the latest schema (creating it when empty)."""
    from registry import migrate

    engine = make_engine(url)
    try:
        migrate.upgrade(engine)
    finally:
        engine.dispose()


@dataclass
class Registry:
    """The registry as one object: every method is a unit of work with its own transaction."""

    db: Database
    store: ArtifactStore
    hooks: CommitHooks = field(default_factory=CommitHooks)

    @contextmanager
    def _write(self, *changes: Topic) -> Iterator[Session]:
        with self.db.write() as session:
            yield session
        self.hooks.fire(changes)  # reached only when the commit succeeded

    @contextmanager
    def _read(self) -> Iterator[Session]:
        with self.db.read() as session:
            yield session

    def schema_is_current(self) -> bool:
        """Return whether the database answers and is migrated to the latest revision."""
        from registry import migrate

        return migrate.is_up_to_date(self.db.engine)

    # -- models, versions, aliases -------------------------------------------------------

    def register_version(self, *, name: str, bundle: Bundle, created_by: str,
                         metadata: Mapping[str, Any] | None = None, alias: str | None = None,
                         alias_note: str = "set at registration") -> ModelVersion:
        """Register an exported artifact set as the next version (see ``register_version``)."""
        with self._write("models") as session:
            return register_version(session=session, store=self.store, name=name,
                                    bundle=bundle, created_by=created_by, metadata=metadata,
                                    alias=alias, alias_note=alias_note)

    def register_graph(self, *, name: str, artifacts: Mapping[str, bytes | Path],
                       metadata: ModelMetadata, created_by: str,
                       alias: str | None = None) -> ModelVersion:
        """Register bare files with hand-written metadata (not servable: no artifact set).

        For graphs outside the FiLM export (``tipforce models register --onnx``); the
        server serves only versions registered with :meth:`register_version`.
        """
        with self._write("models") as session:
            version = register_model_version(session=session, store=self.store, name=name,
                                             artifacts=artifacts, metadata=metadata,
                                             created_by=created_by)
            if alias:
                set_alias(session=session, name=name, alias=alias, version=version.version,
                          moved_by=created_by, note="set at registration")
            return version

    def list_models(self) -> list[RegisteredModel]:
        """Return every model with its latest version and aliases."""
        with self._read() as session:
            return list_models(session=session)

    def list_versions(self, name: str) -> list[ModelVersion]:
        """Return every version of a model, oldest first."""
        with self._read() as session:
            return list_versions(session=session, name=name)

    def resolve_model(self, ref: str) -> ModelVersion:
        """Return the version ``name``, ``name@3`` or ``name@alias`` names."""
        with self._read() as session:
            return resolve_model(session=session, ref=ref)

    def get_model_version(self, name: str, ref: str | int | None = None) -> ModelVersion:
        """Return a version by number or alias, or (ref None) the newest ready one."""
        with self._read() as session:
            return get_model_version(session=session, name=name, ref=ref)

    def get_model_version_by_id(self, model_version_id: int) -> ModelVersion:
        """Return a version by its database id."""
        with self._read() as session:
            return get_model_version_by_id(session=session, model_version_id=model_version_id)

    def set_version_status(self, *, name: str, version: int,
                           status: VersionStatus) -> ModelVersion:
        """Archive a version or make it ready again."""
        with self._write("models") as session:
            return set_version_status(session=session, name=name, version=version,
                                      status=status)

    def set_alias(self, *, name: str, alias: str, version: int, moved_by: str,
                  note: str = "") -> AliasEvent:
        """Point ``name@alias`` at a version and record the move."""
        with self._write("models") as session:
            return set_alias(session=session, name=name, alias=alias, version=version,
                             moved_by=moved_by, note=note)

    def rollback_alias(self, *, name: str, alias: str, moved_by: str,
                       note: str = "") -> AliasEvent:
        """Move an alias back to the version it pointed at before its last move."""
        with self._write("models") as session:
            return rollback_alias(session=session, name=name, alias=alias, moved_by=moved_by,
                                  note=note)

    def delete_alias(self, *, name: str, alias: str, moved_by: str,
                     note: str = "") -> AliasEvent:
        """Remove an alias; the history keeps the removal."""
        with self._write("models") as session:
            return delete_alias(session=session, name=name, alias=alias, moved_by=moved_by,
                                note=note)

    def alias_history(self, name: str, alias: str | None = None) -> list[AliasEvent]:
        """Return every recorded move of a model's aliases (or of one alias), oldest first."""
        with self._read() as session:
            return alias_history(session=session, name=name, alias=alias)

    # -- API keys --------------------------------------------------------------------------

    def create_api_key(self, *, name: str, scopes: Iterable[str],
                       created_by: str) -> tuple[ApiKey, str]:
        """Create a key; return it with its token (shown once)."""
        with self._write("keys") as session:
            return create_api_key(session=session, name=name, scopes=scopes,
                                  created_by=created_by)

    def verify_api_key(self, token: str, scope: Scope | None = None) -> ApiKey:
        """Return the key a token belongs to; raise unless valid, active (and scoped)."""
        with self._read() as session:
            return verify_api_key(session=session, token=token, scope=scope)

    def list_api_keys(self, *, include_revoked: bool = True) -> list[ApiKey]:
        """Return API keys, oldest first."""
        with self._read() as session:
            return list_api_keys(session=session, include_revoked=include_revoked)

    def revoke_api_key(self, key_id: str) -> ApiKey:
        """Revoke a key; later requests with its token are refused."""
        with self._write("keys") as session:
            return revoke_api_key(session=session, key_id=key_id)

    # -- support trials --------------------------------------------------------------------

    def store_support_trial(self, *, data: bytes, filename: str, surface: str, tool: str,
                            uploaded_by: str, n_rows: int | None = None,
                            meta: dict[str, Any] | None = None) -> SupportTrial:
        """Store an uploaded trial file once by digest (a re-upload returns the first)."""
        with self._write("trials") as session:
            return store_support_trial(session=session, store=self.store, data=data,
                                       filename=filename, surface=surface, tool=tool,
                                       uploaded_by=uploaded_by, n_rows=n_rows, meta=meta)

    def get_support_trial(self, digest: str) -> SupportTrial:
        """Return a stored trial's record by digest."""
        with self._read() as session:
            return get_support_trial(session=session, digest=digest)

    def find_support_trials(self, digests: Iterable[str]) -> dict[str, SupportTrial]:
        """Return the stored records among these digests (missing ones absent)."""
        with self._read() as session:
            return find_support_trials(session=session, digests=digests)

    def list_support_trials(self, *, surface: str | None = None,
                            tool: str | None = None) -> list[SupportTrial]:
        """Return stored trials, optionally of one surface and/or tool, newest first."""
        with self._read() as session:
            return list_support_trials(session=session, surface=surface, tool=tool)

    def load_support_trial(self, digest: str) -> bytes:
        """Return a stored trial's bytes, verified against its digest."""
        with self._read() as session:
            return load_support_trial(session=session, store=self.store, digest=digest)

    # -- contexts (thin: the adaptation work owns their flows) -----------------------------

    def context_for_inference(self, *, model_version_id: int, surface: str | None = None,
                              tool: str | None = None,
                              context_id: int | None = None) -> Context:
        """Return the active context a request names (by id, or by surface and tool)."""
        with self._read() as session:
            return context_for_inference(session=session, model_version_id=model_version_id,
                                         surface=surface, tool=tool, context_id=context_id)

    def list_contexts(self, *, model_version_id: int | None = None,
                      model_ref: str | None = None,
                      include_retired: bool = False) -> list[Context]:
        """Return contexts, optionally of one version (by id, or by a ``name@v`` reference)."""
        with self._read() as session:
            if model_ref is not None:
                model_version_id = resolve_model(session=session, ref=model_ref).id
            return list_contexts(session=session, model_version_id=model_version_id,
                                 include_retired=include_retired)

    def get_context(self, *, model_version_id: int, surface: str, tool: str) -> Context:
        """Return the context of one (model version, surface, tool), whatever its status."""
        with self._read() as session:
            return get_context(session=session, model_version_id=model_version_id,
                               surface=surface, tool=tool)

    def get_context_by_id(self, context_id: int) -> Context:
        """Return a context by id."""
        with self._read() as session:
            return get_context_by_id(session=session, context_id=context_id)

    def context_history(self, context_id: int) -> list[ContextRevision]:
        """Return a context's revisions, oldest first."""
        with self._read() as session:
            return context_history(session=session, context_id=context_id)

    def retire_context(self, *, context_id: int, retired_by: str) -> Context:
        """Retire a context (inference falls back to the baseline)."""
        with self._write("contexts") as session:
            return retire_context(session=session, context_id=context_id,
                                  retired_by=retired_by)

    def export_contexts(self, *, model_ref: str, history: bool = False,
                        include_retired: bool = False) -> ContextExport:
        """Return the contexts of the version ``model_ref`` names as an export document."""
        with self._read() as session:
            version = resolve_model(session=session, ref=model_ref)
            return export_contexts(session=session, model_version_id=version.id,
                                   history=history, include_retired=include_retired)

    def import_contexts(self, *, document: ContextExport, created_by: str,
                        target_ref: str | None = None) -> list[Context]:
        """Add an export document's revisions as ``imported`` revisions."""
        with self._write("contexts") as session:
            return import_contexts(session=session, document=document, created_by=created_by,
                                   target_ref=target_ref)

    # -- jobs (thin: the adaptation work owns their flows) ---------------------------------

    def enqueue_adaptation(self, *, model_version_id: int, surface: str, tool: str,
                           trials: Sequence[NewTrial], created_by: str, max_attempts: int,
                           inputs: Callable[[Sequence[SupportTrial]], AdaptationInputs]
                           ) -> Job:
        """Store the support trials and their queued job in one transaction.

        ``inputs`` builds the job's inputs from the stored trials' records (their digests),
        so a crash leaves either the trials and the job, or neither.
        """
        with self._write("trials", "jobs") as session:
            stored = [store_support_trial(session=session, store=self.store, data=t.data,
                                          filename=t.filename, surface=surface, tool=tool,
                                          uploaded_by=created_by, n_rows=t.n_rows,
                                          meta=t.meta) for t in trials]
            return enqueue_job(session=session, model_version_id=model_version_id,
                               surface=surface, tool=tool, created_by=created_by,
                               max_attempts=max_attempts, inputs=inputs(stored))

    def finish_adaptation(self, *, job_id: str, outcome: AdaptOutcome,
                          created_by: str) -> tuple[Job, Context | None]:
        """Record a job's outcome: an accepted fit's revision and the job's end commit together.

        Fires ``jobs`` and ``contexts`` after the commit, so the served context changes in
        the caches only once it is durable (see ``registry.jobs.flows.finish_adaptation``).
        """
        with self._write("jobs", "contexts") as session:
            return finish_adaptation(session=session, job_id=job_id, outcome=outcome,
                                     created_by=created_by)

    def get_job(self, job_id: str) -> Job:
        """Return a job by id."""
        with self._read() as session:
            return get_job(session=session, job_id=job_id)

    def list_jobs(self, *, state: JobState | None = None, limit: int = 100) -> list[Job]:
        """Return jobs, newest first, optionally in one state."""
        with self._read() as session:
            return list_jobs(session=session, state=state, limit=limit)

    def latest_decisions(self, model_version_id: int) -> dict[tuple[str, str], Job]:
        """Return the newest succeeded or rejected job per (surface, tool) of a version."""
        with self._read() as session:
            return latest_decisions(session=session, model_version_id=model_version_id)

    def cancel_job(self, job_id: str) -> Job:
        """Cancel a queued or running job."""
        with self._write("jobs") as session:
            return cancel_job(session=session, job_id=job_id)

    def claim_next_job(self, *, worker: str) -> Job | None:
        """Move the oldest queued job to running for this worker (None when none waits)."""
        with self._write("jobs") as session:
            return claim_next_job(session=session, worker=worker)

    def heartbeat(self, *, job_id: str, worker: str) -> Job:
        """Record that the worker running this job is alive."""
        with self._write("jobs") as session:
            return heartbeat(session=session, job_id=job_id, worker=worker)

    def complete_job(self, *, job_id: str, result: dict[str, Any]) -> Job:
        """Mark a running job succeeded with its result."""
        with self._write("jobs") as session:
            return complete_job(session=session, job_id=job_id, result=result)

    def fail_job(self, *, job_id: str, error: str, retry: bool = False) -> Job:
        """Mark a running job failed, or queue it again when ``retry`` and attempts remain."""
        with self._write("jobs") as session:
            return fail_job(session=session, job_id=job_id, error=error, retry=retry)

    def recover_stale_jobs(self, *, stale_after: timedelta | None = None) -> list[Job]:
        """Requeue (or fail) running jobs whose worker stopped beating."""
        with self._write("jobs") as session:
            return recover_stale_jobs(session=session, stale_after=stale_after)
