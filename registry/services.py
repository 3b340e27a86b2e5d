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
    ctx = registry.context_for_inference(model_version_id=version.id,
                                         labels={"surface": "steel", "tool": "soft"})

Contexts (and jobs, support trials) are named by ``labels``: every context label of the
version's signal schema (``version.signals``). ``surface=`` and ``tool=`` still name the
swab's two, so ``context_for_inference(..., surface="steel", tool="soft")`` is the same call.

The session-level functions re-exported below (keyword-only, session first) are the
building blocks the methods compose; tests and multi-step flows use them inside one
``Database.write()``. Entities are frozen pydantic models; no ORM row leaves the package.
Errors derive from ``registry.errors.RegistryError`` and carry a ``code``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    Adapter,
    AdaptFn,
    AdaptOutcome,
    AdaptRequest,
    ReadaptItem,
    ReadaptResult,
    readapt_plan,
    record_adaptation,
)
from registry.contexts.records import Readout, Validation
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
from registry.hooks import CommitHooks, Topic
from registry.jobs.adapter import ServedAdapter, readout_of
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
    latest_decisions_by_key,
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
    VersionDeletion,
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
    PRODUCTION,
    get_model_version,
    get_model_version_by_id,
    list_models,
    list_versions,
    parse_model_ref,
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
from registry.units.contexts import ContextUnits
from registry.units.jobs import JobUnits, NewTrial
from registry.units.keys import KeyUnits
from registry.units.models import ModelUnits
from registry.units.trials import TrialUnits

__all__ = [
    "DEFAULT_ENCODING",
    "HEAD_ROLE",
    "NOMINAL_FSR_COEFFS",
    "PRODUCTION",
    "SPEC_ROLE",
    "AdaptFn",
    "AdaptOutcome",
    "AdaptRequest",
    "AdaptationInputs",
    "Adapter",
    "AliasEvent",
    "ApiKey",
    "ArtifactStore",
    "Bundle",
    "CommitHooks",
    "Context",
    "ContextExport",
    "ContextRevision",
    "Database",
    "Job",
    "JobState",
    "LocalArtifactStore",
    "ModelMetadata",
    "ModelVersion",
    "NewRevision",
    "NewTrial",
    "ReadaptItem",
    "ReadaptResult",
    "Readout",
    "RegisteredModel",
    "Registry",
    "RegistryConfig",
    "Scope",
    "ServedAdapter",
    "SupportTrial",
    "Topic",
    "TrialFile",
    "Validation",
    "VersionDeletion",
    "VersionStatus",
    "add_revision",
    "alias_history",
    "cancel_job",
    "check_key",
    "claim_next_job",
    "complete_job",
    "context_for_inference",
    "context_history",
    "create_api_key",
    "default_data_dir",
    "default_database_url",
    "delete_alias",
    "enqueue_job",
    "export_contexts",
    "fail_job",
    "files_by_role",
    "find_support_trials",
    "finish_adaptation",
    "get_context",
    "get_context_by_id",
    "get_job",
    "get_model_version",
    "get_model_version_by_id",
    "get_support_trial",
    "heartbeat",
    "import_contexts",
    "latest_decisions",
    "latest_decisions_by_key",
    "list_api_keys",
    "list_contexts",
    "list_jobs",
    "list_models",
    "list_support_trials",
    "list_versions",
    "load_support_trial",
    "make_engine",
    "metadata_from_spec",
    "normalise_url",
    "parse_export",
    "parse_model_ref",
    "readapt_plan",
    "readout_of",
    "record_adaptation",
    "recover_stale_jobs",
    "register_model_version",
    "register_version",
    "resolve_model",
    "retire_context",
    "revoke_api_key",
    "rollback_alias",
    "set_alias",
    "set_version_status",
    "sha256_bytes",
    "sha256_file",
    "store_support_trial",
    "touch_api_key",
    "upgrade_database",
    "verify_api_key",
]


def upgrade_database(url: str) -> None:
    """Migrate the database at ``url`` to the latest schema (creating it when empty)."""
    from registry import migrate

    engine = make_engine(url)
    try:
        migrate.upgrade(engine)
    finally:
        engine.dispose()


@dataclass
class Registry(ModelUnits, KeyUnits, TrialUnits, ContextUnits, JobUnits):
    """The registry as one object: every method is a unit of work with its own transaction.

    The methods of each area are in ``registry.units``; this class holds what they share.
    """

    db: Database
    store: ArtifactStore
    hooks: CommitHooks = field(default_factory=CommitHooks)

    def schema_is_current(self) -> bool:
        """Return whether the database answers and is migrated to the latest revision."""
        from registry import migrate

        return migrate.is_up_to_date(self.db.engine)
