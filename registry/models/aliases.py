"""Aliases: mutable pointers to versions, every move recorded in an append-only history."""

from __future__ import annotations

import logging
from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from registry.base import check_name, utcnow
from registry.contexts.service import active_context_keys
from registry.errors import ConflictError, InvalidError, NotFoundError
from registry.models.entities import AliasAction, AliasEvent
from registry.models.orm import AliasEventRow, ModelAliasRow, ModelVersionRow, RegisteredModelRow
from registry.models.service import LATEST

log = logging.getLogger(__name__)


def _check_alias(alias: str) -> str:
    check_name(alias, what="alias")
    if alias.isdigit() or alias == LATEST:  # any digits: '٣' would read as 3 elsewhere
        raise InvalidError(
            f"alias {alias!r} would be read as a version; choose a name with letters",
            alias=alias)
    return alias


def _locked_model(session: Session, name: str) -> RegisteredModelRow:
    # Lock the model row so two concurrent moves of its aliases are applied one after
    # the other and each history entry's from_version is the true previous target.
    row = session.scalar(select(RegisteredModelRow).where(RegisteredModelRow.name == name)
                         .with_for_update())
    if row is None:
        raise NotFoundError(f"no model named {name!r}", name=name)
    return row


def _event_entity(name: str, row: AliasEventRow) -> AliasEvent:
    return AliasEvent(id=row.id, name=name, alias=row.alias, action=row.action,  # type: ignore[arg-type]
                      from_version=row.from_version, to_version=row.to_version,
                      moved_at=row.moved_at, moved_by=row.moved_by, note=row.note)


def lost_contexts(*, session: Session, model_id: int, from_version: int | None,
                  to_version: int) -> list[str]:
    """Return the keys of the contexts ``from_version`` serves and ``to_version`` lacks."""
    if from_version is None or from_version == to_version:
        return []
    kept = set(active_context_keys(session=session, model_id=model_id, version=to_version))
    return [k for k in active_context_keys(session=session, model_id=model_id,
                                           version=from_version) if k not in kept]


def alias_target(*, session: Session, name: str, alias: str) -> tuple[int, int | None]:
    """Return the model's id and the version ``name@alias`` points at (None: no such alias)."""
    model = session.scalar(select(RegisteredModelRow).where(RegisteredModelRow.name == name))
    if model is None:
        raise NotFoundError(f"no model named {name!r}", name=name)
    version = session.scalar(select(ModelAliasRow.version).where(
        ModelAliasRow.model_id == model.id, ModelAliasRow.alias == alias))
    return model.id, version


def _check_kept(session: Session, model: RegisteredModelRow, alias: str,
                from_version: int | None, to_version: int) -> None:
    lost = lost_contexts(session=session, model_id=model.id, from_version=from_version,
                         to_version=to_version)
    if not lost:
        return
    shown = "; ".join(lost[:10]) + (f"; … ({len(lost)} in all)" if len(lost) > 10 else "")
    raise ConflictError(
        f"moving {model.name}@{alias} from version {from_version} to {to_version} would "
        f"drop {len(lost)} context(s) that version {from_version} serves and version "
        f"{to_version} lacks: {shown}. Re-adapt them onto version {to_version} first "
        f"(`tipforce models alias {model.name} {alias} {to_version} --readapt`, or "
        '"readapt": true in the PUT body), or move anyway with --force / "force": true '
        "(those regimes are then served with z₀)",
        alias=alias, from_version=from_version, to_version=to_version, missing=lost)


def _move(session: Session, model: RegisteredModelRow, alias: str, to_version: int | None,
          action: AliasAction, by: str, note: str, force: bool = False) -> AliasEvent:
    current = session.scalar(select(ModelAliasRow).where(
        ModelAliasRow.model_id == model.id, ModelAliasRow.alias == alias))
    now = utcnow()
    from_version = current.version if current else None
    if to_version is not None and not force:
        _check_kept(session, model, alias, from_version, to_version)
    if to_version is None:
        if current is None:
            raise NotFoundError(f"model {model.name!r} has no alias {alias!r}", alias=alias)
        session.delete(current)
    elif current is None:
        session.add(ModelAliasRow(model_id=model.id, alias=alias, version=to_version,
                                  updated_at=now, updated_by=by))
    else:
        current.version, current.updated_at, current.updated_by = to_version, now, by
    event = AliasEventRow(model_id=model.id, alias=alias, action=action,
                          from_version=from_version, to_version=to_version, moved_at=now,
                          moved_by=by, note=note)
    session.add(event)
    session.flush()
    log.info("alias %s@%s: %s -> %s (%s by %s)", model.name, alias, from_version, to_version,
             action, by)
    return _event_entity(model.name, event)


def set_alias(*, session: Session, name: str, alias: str, version: int, moved_by: str,
              note: str = "", force: bool = False) -> AliasEvent:
    """Point ``name@alias`` at a version (creating the alias) and record the move.

    Refused (ConflictError listing them) when the version lacks active contexts that the
    alias's current version serves, unless ``force``.
    """
    _check_alias(alias)
    model = _locked_model(session, name)
    exists = session.scalar(select(ModelVersionRow.id).where(
        ModelVersionRow.model_id == model.id, ModelVersionRow.version == version))
    if exists is None:
        raise NotFoundError(f"model {name!r} has no version {version}", name=name,
                            version=version)
    return _move(session, model, alias, version, "set", moved_by, note, force)


def delete_alias(*, session: Session, name: str, alias: str, moved_by: str,
                 note: str = "") -> AliasEvent:
    """Remove an alias; the history keeps the removal."""
    model = _locked_model(session, name)
    return _move(session, model, alias, None, "delete", moved_by, note)


def rollback_alias(*, session: Session, name: str, alias: str, moved_by: str,
                   note: str = "", force: bool = False) -> AliasEvent:
    """Move an alias back to the version it pointed at before its last move.

    Refused like ``set_alias`` when that version lacks contexts served now, unless ``force``.
    """
    model = _locked_model(session, name)
    last = session.scalar(select(AliasEventRow).where(
        AliasEventRow.model_id == model.id, AliasEventRow.alias == alias)
        .order_by(AliasEventRow.id.desc()).limit(1))
    if last is None:
        raise NotFoundError(f"model {name!r} has no alias {alias!r}", alias=alias)
    if last.from_version is None:
        raise ConflictError(
            f"{name}@{alias} has no earlier version to roll back to (it was created by its "
            "last move); use `alias --delete` to remove it", alias=alias)
    return _move(session, model, alias, last.from_version, "rollback", moved_by, note, force)


def alias_history(*, session: Session, name: str, alias: str | None = None) -> list[AliasEvent]:
    """Return every recorded move of a model's aliases (or of one alias), oldest first."""
    model = session.scalar(select(RegisteredModelRow).where(RegisteredModelRow.name == name))
    if model is None:
        raise NotFoundError(f"no model named {name!r}", name=name)
    query = select(AliasEventRow).where(AliasEventRow.model_id == model.id)
    if alias is not None:
        query = query.where(AliasEventRow.alias == alias)
    return [_event_entity(name, r) for r in session.scalars(query.order_by(AliasEventRow.id))]


def version_at(*, session: Session, name: str, alias: str, when: datetime) -> int | None:
    """Return the version an alias pointed at just after ``when`` (a datetime), or None."""
    events = [e for e in alias_history(session=session, name=name, alias=alias)
              if e.moved_at <= when]
    return events[-1].to_version if events else None
