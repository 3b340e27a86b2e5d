"""The units of work on models, versions and aliases: registration, lookup, alias moves."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from registry.models.aliases import alias_history, delete_alias, rollback_alias, set_alias
from registry.models.entities import (
    AliasEvent,
    ModelMetadata,
    ModelVersion,
    RegisteredModel,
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
from registry.units.base import UnitOfWork


class ModelUnits(UnitOfWork):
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
