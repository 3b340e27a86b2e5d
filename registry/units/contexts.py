"""The units of work on contexts: the served context, lookups, retiring, export and import.

Thin: the adaptation flows (registry/contexts/flows.py) own how revisions are made.
"""

from __future__ import annotations

from collections.abc import Mapping

from registry.contexts.entities import Context, ContextRevision
from registry.contexts.service import (
    context_for_inference,
    context_history,
    delete_context_tag,
    get_context,
    get_context_by_id,
    list_contexts,
    retire_context,
    set_context_tag,
)
from registry.contexts.transfer import ContextExport, export_contexts, import_contexts
from registry.models.service import resolve_model
from registry.units.base import UnitOfWork


class ContextUnits(UnitOfWork):
    """Read, retire, export and import contexts."""

    def context_for_inference(self, *, model_version_id: int,
                              labels: Mapping[str, str] | None = None,
                              surface: str | None = None, tool: str | None = None,
                              context_id: int | None = None) -> Context:
        """Return the active context a request names (by id, or by labels / surface, tool)."""
        with self._read() as session:
            return context_for_inference(session=session, model_version_id=model_version_id,
                                         labels=labels, surface=surface, tool=tool,
                                         context_id=context_id)

    def list_contexts(self, *, model_version_id: int | None = None,
                      model_ref: str | None = None, include_retired: bool = False,
                      labels: Mapping[str, str] | None = None, surface: str | None = None,
                      tool: str | None = None) -> list[Context]:
        """Return contexts, optionally of one version (by id, or by a ``name@v`` reference).

        ``labels`` (or ``surface`` and/or ``tool``) keep the contexts with every given label.
        """
        with self._read() as session:
            if model_ref is not None:
                model_version_id = resolve_model(session=session, ref=model_ref).id
            return list_contexts(session=session, model_version_id=model_version_id,
                                 include_retired=include_retired, labels=labels,
                                 surface=surface, tool=tool)

    def get_context(self, *, model_version_id: int, labels: Mapping[str, str] | None = None,
                    surface: str | None = None, tool: str | None = None) -> Context:
        """Return the context of one (model version, labels), whatever its status."""
        with self._read() as session:
            return get_context(session=session, model_version_id=model_version_id,
                               labels=labels, surface=surface, tool=tool)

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

    def set_context_tag(self, *, context_id: int, key: str, value: str,
                        set_by: str) -> Context:
        """Set a tag on a context; return the context."""
        with self._write("contexts") as session:
            return set_context_tag(session=session, context_id=context_id, key=key,
                                   value=value, set_by=set_by)

    def delete_context_tag(self, *, context_id: int, key: str) -> Context:
        """Delete a tag of a context; return the context."""
        with self._write("contexts") as session:
            return delete_context_tag(session=session, context_id=context_id, key=key)

    def export_contexts(self, *, model_ref: str, history: bool = False,
                        include_retired: bool = False,
                        labels: Mapping[str, str] | None = None) -> ContextExport:
        """Return the contexts of the version ``model_ref`` names as an export document."""
        with self._read() as session:
            version = resolve_model(session=session, ref=model_ref)
            return export_contexts(session=session, model_version_id=version.id,
                                   history=history, include_retired=include_retired,
                                   labels=labels)

    def import_contexts(self, *, document: ContextExport, created_by: str,
                        target_ref: str | None = None,
                        labels: Mapping[str, str] | None = None,
                        revive: bool = False) -> list[Context]:
        """Add an export document's revisions as ``imported`` revisions."""
        with self._write("contexts") as session:
            return import_contexts(session=session, document=document, created_by=created_by,
                                   target_ref=target_ref, labels=labels, revive=revive)
