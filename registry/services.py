"""Every registry service and entity in one place, for the HTTP layer and scripts.

Services are keyword-only functions taking the session first; wrap each unit of work in
``Database.write()`` (commits) or ``Database.read()``. Entities are frozen pydantic models;
no ORM row leaves the package. Errors derive from ``registry.errors.RegistryError`` and
carry a ``code``.

Example (what a route or a worker does)::

    db = Database.from_url(RegistryConfig.from_env().database_url)
    store = LocalArtifactStore(RegistryConfig.from_env().artifacts_dir)
    with db.read() as session:
        version = resolve_model(session=session, ref="tipforce-lstm@production")
        ctx = context_for_inference(session=session, model_version_id=version.id,
                                    surface="steel", tool="soft")
    onnx = store.get(version.artifact("model").sha256)  # verified, or ArtifactIntegrityError

On SQLite use ``db.write()`` for every unit of work that writes (it takes the write lock
up front); at start-up of a single-process server call
``recover_stale_jobs(session=..., stale_after=None)``.
"""

from __future__ import annotations

from registry.artifacts import ArtifactStore, LocalArtifactStore, sha256_bytes
from registry.config import RegistryConfig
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
    Job,
    cancel_job,
    claim_next_job,
    complete_job,
    enqueue_job,
    fail_job,
    get_job,
    heartbeat,
    list_jobs,
    recover_stale_jobs,
)
from registry.keys.service import (
    ApiKey,
    create_api_key,
    list_api_keys,
    revoke_api_key,
    touch_api_key,
    verify_api_key,
)
from registry.models.aliases import alias_history, delete_alias, rollback_alias, set_alias
from registry.models.entities import AliasEvent, ModelMetadata, ModelVersion, RegisteredModel
from registry.models.service import (
    get_model_version,
    get_model_version_by_id,
    list_models,
    list_versions,
    register_model_version,
    resolve_model,
    set_version_status,
)
from registry.trials.service import (
    SupportTrial,
    find_support_trials,
    get_support_trial,
    list_support_trials,
    load_support_trial,
    store_support_trial,
)

__all__ = [
    "AdaptFn", "AdaptOutcome", "AdaptRequest", "AliasEvent", "ApiKey", "ArtifactStore",
    "Context", "ContextExport", "ContextRevision", "Database", "Job", "LocalArtifactStore",
    "ModelMetadata", "ModelVersion", "NewRevision", "ReadaptItem", "ReadaptResult",
    "RegisteredModel", "RegistryConfig", "SupportTrial", "add_revision", "alias_history",
    "cancel_job", "claim_next_job", "complete_job", "context_for_inference", "context_history",
    "create_api_key", "delete_alias", "enqueue_job", "export_contexts", "fail_job",
    "find_support_trials", "finish_adaptation", "get_context", "get_context_by_id", "get_job",
    "get_model_version", "get_model_version_by_id", "get_support_trial", "heartbeat",
    "import_contexts", "list_api_keys", "list_contexts", "list_jobs", "list_models",
    "list_support_trials", "list_versions", "load_support_trial", "make_engine",
    "parse_export", "readapt_plan", "readapt_version", "recover_stale_jobs",
    "register_model_version", "resolve_model", "retire_context", "revoke_api_key",
    "rollback_alias", "set_alias", "set_version_status", "sha256_bytes", "store_support_trial",
    "touch_api_key", "verify_api_key",
]
