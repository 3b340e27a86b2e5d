"""The units of work on models, versions and aliases: registration, lookup, alias moves."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from registry.contexts.flows import Adapter, ReadaptResult
from registry.errors import InvalidError
from registry.models.aliases import (
    alias_history,
    alias_target,
    delete_alias,
    lost_contexts,
    rollback_alias,
    set_alias,
)
from registry.models.deletion import delete_version
from registry.models.entities import (
    AliasEvent,
    ModelMetadata,
    ModelVersion,
    RegisteredModel,
    VersionDeletion,
    VersionStatus,
)
from registry.models.registration import Bundle, register_version
from registry.models.service import (
    get_model_version,
    get_model_version_by_id,
    list_models,
    list_versions,
    register_model_version,
    resolve_model,
    set_version_status,
)
from registry.models.tags import delete_version_tag, set_version_tag
from registry.units.readapt import ReadaptUnits


class ModelUnits(ReadaptUnits):
    """Register versions, look them up, archive them and move their aliases."""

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
        """Return a version by number or alias; ref None: @production, else the newest ready."""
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

    def delete_version(self, *, name: str, version: int, deleted_by: str,
                       note: str = "") -> VersionDeletion:
        """Delete a version with its contexts and jobs (refused while an alias points at it)."""
        with self._write("models", "contexts", "jobs") as session:
            return delete_version(session=session, name=name, version=version,
                                  deleted_by=deleted_by, note=note)

    def set_version_tag(self, *, name: str, version: int, key: str, value: str,
                        set_by: str) -> dict[str, str]:
        """Set a tag on a version; return its tags."""
        with self._write("models") as session:
            return set_version_tag(session=session, name=name, version=version, key=key,
                                   value=value, set_by=set_by)

    def delete_version_tag(self, *, name: str, version: int, key: str) -> dict[str, str]:
        """Delete a tag of a version; return the tags left."""
        with self._write("models") as session:
            return delete_version_tag(session=session, name=name, version=version, key=key)

    def set_alias(self, *, name: str, alias: str, version: int, moved_by: str,
                  note: str = "", force: bool = False) -> AliasEvent:
        """Point ``name@alias`` at a version and record the move.

        Refused when the version lacks contexts the alias's version serves, unless ``force``.
        """
        with self._write("models") as session:
            return set_alias(session=session, name=name, alias=alias, version=version,
                             moved_by=moved_by, note=note, force=force)

    def promote(self, *, name: str, alias: str, version: int, moved_by: str, note: str = "",
                force: bool = False, adapt: Adapter | None = None
                ) -> tuple[AliasEvent, list[ReadaptResult]]:
        """Re-adapt onto ``version`` the contexts it lacks, then point the alias at it.

        The contexts come from the alias's current version and its stored support trials
        (``readapt`` with ``adapt``, the caller's adapter: the server's gated one). A context
        the gate rejects stays missing, so the move is then refused as ``set_alias`` refuses
        it (unless ``force``); the contexts that were rebuilt are kept either way.
        """
        with self._read() as session:
            target = get_model_version(session=session, name=name, ref=version)
            model_id, current = alias_target(session=session, name=name, alias=alias)
            lost = lost_contexts(session=session, model_id=model_id, from_version=current,
                                 to_version=version)
            source = (get_model_version(session=session, name=name, ref=current)
                      if lost and current is not None else None)
        results: list[ReadaptResult] = []
        if source is not None:
            if adapt is None:
                raise InvalidError("re-adapting needs an adapter: run it through the server "
                                   "or `tipforce models alias --readapt`")
            results = self.readapt(source_version_id=source.id, target_version_id=target.id,
                                   adapter=adapt, created_by=moved_by, keys=lost)
        event = self.set_alias(name=name, alias=alias, version=version, moved_by=moved_by,
                               note=note, force=force)
        return event, results

    def rollback_alias(self, *, name: str, alias: str, moved_by: str,
                       note: str = "", force: bool = False) -> AliasEvent:
        """Move an alias back to the version it pointed at before its last move."""
        with self._write("models") as session:
            return rollback_alias(session=session, name=name, alias=alias, moved_by=moved_by,
                                  note=note, force=force)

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
