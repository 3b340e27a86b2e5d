"""Tags on model versions (MLflow's model version tags): set, replace, delete."""

from __future__ import annotations

from sqlalchemy.orm import Session

from registry.models.orm import ModelVersionTagRow
from registry.models.service import _version_row
from registry.tagging import drop_tag, put_tag, tags_of


def set_version_tag(*, session: Session, name: str, version: int, key: str, value: str,
                    set_by: str) -> dict[str, str]:
    """Set a tag on a version; return all its tags."""
    row = _version_row(session, name, version)
    put_tag(session, ModelVersionTagRow, "model_version_id", row.id, key, value, set_by)
    return tags_of(session, ModelVersionTagRow.model_version_id, ModelVersionTagRow,
                   [row.id])[row.id]


def delete_version_tag(*, session: Session, name: str, version: int,
                       key: str) -> dict[str, str]:
    """Delete a tag of a version; return the tags left."""
    row = _version_row(session, name, version)
    drop_tag(session, ModelVersionTagRow, "model_version_id", row.id, key,
             f"{name}@{version}")
    return tags_of(session, ModelVersionTagRow.model_version_id, ModelVersionTagRow,
                   [row.id])[row.id]
