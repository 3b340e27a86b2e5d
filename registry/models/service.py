"""Services for model versions: register, resolve by name/version/alias, list, archive."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from registry.artifacts import ArtifactStore
from registry.base import check_name, utcnow
from registry.db import insert_ignore
from registry.errors import InvalidError, NotFoundError
from registry.labels import schema_invalid
from registry.models.entities import (
    Artifact,
    ModelMetadata,
    ModelVersion,
    RegisteredModel,
    VersionStatus,
    schema_from_doc,
)
from registry.models.orm import (
    ModelAliasRow,
    ModelArtifactRow,
    ModelVersionRow,
    ModelVersionTagRow,
    RegisteredModelRow,
)
from registry.tagging import tags_of
from signals.schema import SchemaError, SignalSchema

log = logging.getLogger(__name__)
LATEST = "latest"
#: The alias an unversioned reference resolves to when the model has it.
PRODUCTION = "production"


def parse_model_ref(ref: str) -> tuple[str, str | None]:
    """Split ``name``, ``name@3`` or ``name@production`` into (name, version-or-alias)."""
    name, sep, rest = ref.partition("@")
    if sep and not rest:
        raise InvalidError(f"model reference {ref!r} ends with '@'; write name@version or "
                           "name@alias", ref=ref)
    return name, (rest or None)


def to_entity(row: ModelVersionRow, aliases: tuple[str, ...] = (),
              tags: dict[str, str] | None = None) -> ModelVersion:
    """Convert a version row (with its artifacts loaded) to an entity."""
    return ModelVersion(
        id=row.id, name=row.model.name, version=row.version, status=row.status,  # type: ignore[arg-type]
        architecture=row.architecture, config=row.config, features=row.features,  # type: ignore[arg-type]
        window_t=row.window_t, sample_rate_hz=row.sample_rate_hz,
        normalisation=row.normalisation, fsr_calibration=row.fsr_calibration,  # type: ignore[arg-type]
        d_z=row.d_z, data_digest=row.data_digest, metrics=row.metrics, extra=row.extra,
        description=row.description, signal_schema=row.signal_schema,
        base_context=row.base_context,
        artifacts=tuple(Artifact(role=a.role, sha256=a.sha256, size_bytes=a.size_bytes,
                                 filename=a.filename) for a in row.artifacts),
        aliases=aliases, created_at=row.created_at, created_by=row.created_by,
        tags=tags or {})


def _aliases_of(session: Session, row: ModelVersionRow) -> tuple[str, ...]:
    names = session.scalars(
        select(ModelAliasRow.alias)
        .where(ModelAliasRow.model_id == row.model_id, ModelAliasRow.version == row.version)
        .order_by(ModelAliasRow.alias))
    return tuple(names)


def _tags_of(session: Session, row: ModelVersionRow) -> dict[str, str]:
    return tags_of(session, ModelVersionTagRow.model_version_id, ModelVersionTagRow,
                   [row.id])[row.id]


def _model_row(session: Session, name: str) -> RegisteredModelRow:
    row = session.scalar(select(RegisteredModelRow).where(RegisteredModelRow.name == name))
    if row is None:
        raise NotFoundError(f"no model named {name!r}; list them with `tipforce models list`",
                            name=name)
    return row


def check_features(metadata: ModelMetadata) -> SignalSchema:
    """Return the metadata's schema, refusing features that are not its channels in order."""
    try:
        schema = metadata.signals
    except SchemaError as exc:
        raise schema_invalid(exc) from exc
    want = [(c.name, c.unit) for c in schema.channels]
    got = [(f.name, f.unit) for f in metadata.features]
    if got == want:
        return schema
    for i, (g, w) in enumerate(zip(got, want, strict=False)):
        if g != w:
            raise InvalidError(
                f"feature {i + 1} is {g[0]!r} [{g[1]}] but channel {i + 1} of signal schema "
                f"{schema.name!r} is {w[0]!r} [{w[1]}]; a version's features are its "
                "schema's input channels, in order", field=g[0], channel=w[0])
    names = [n for n, _ in want]
    missing, extra = names[len(got):], [n for n, _ in got[len(want):]]
    what = f"missing {missing}" if missing else f"extra {extra}"
    raise InvalidError(
        f"the version has {len(got)} features but signal schema {schema.name!r} has "
        f"{len(want)} input channels ({what}); its channels: {names}",
        field=(missing or extra)[0], missing=missing, extra=extra)


def version_schema(*, session: Session, model_version_id: int) -> tuple[SignalSchema, str]:
    """Return a version's signal schema and its ``name@version``, or raise NotFoundError."""
    found = session.execute(
        select(ModelVersionRow.signal_schema, RegisteredModelRow.name, ModelVersionRow.version)
        .join(RegisteredModelRow, RegisteredModelRow.id == ModelVersionRow.model_id)
        .where(ModelVersionRow.id == model_version_id)).one_or_none()
    if found is None:
        raise NotFoundError(f"no model version with id {model_version_id}",
                            model_version_id=model_version_id)
    doc, name, version = found
    return schema_from_doc(doc), f"{name}@{version}"


def register_model_version(
    *, session: Session, store: ArtifactStore, name: str,
    artifacts: Mapping[str, bytes | Path], metadata: ModelMetadata, created_by: str,
    filenames: Mapping[str, str] | None = None,
) -> ModelVersion:
    """Store the artifacts and record a new version numbered after the model's latest.

    A file's recorded name is ``filenames[role]``, else the path's name, else ``ROLE.onnx``.
    """
    check_name(name, what="model name")
    schema = check_features(metadata)
    if "model" not in artifacts:
        raise InvalidError("artifacts must include the ONNX graph under role 'model'",
                           roles=sorted(artifacts))
    stored: list[ModelArtifactRow] = []
    for role, data in sorted(artifacts.items()):
        check_name(role, what="artifact role")
        content = data.read_bytes() if isinstance(data, Path) else data
        if not content:
            raise InvalidError(f"artifact {role!r} is empty", role=role)
        filename = (filenames or {}).get(role) or (
            data.name if isinstance(data, Path) else f"{role}.onnx")
        digest = store.put(content)
        stored.append(ModelArtifactRow(role=role, sha256=digest, size_bytes=len(content),
                                       filename=filename))
    now = utcnow()
    insert_ignore(session, RegisteredModelRow.__table__,
                  {"name": name, "latest_version": 0, "created_at": now}, ("name",))
    # The UPDATE takes the model row's lock (PostgreSQL) or runs under the write lock
    # (SQLite), so concurrent registrations get consecutive, distinct numbers.
    model_id, version = session.execute(
        update(RegisteredModelRow)
        .where(RegisteredModelRow.name == name)
        .values(latest_version=RegisteredModelRow.latest_version + 1)
        .returning(RegisteredModelRow.id, RegisteredModelRow.latest_version)
    ).one()
    meta = metadata.model_dump(mode="json")
    row = ModelVersionRow(
        model_id=model_id, version=version, status="ready", architecture=meta["architecture"],
        config=meta["config"], features=meta["features"], window_t=meta["window_t"],
        sample_rate_hz=meta["sample_rate_hz"], normalisation=meta["normalisation"],
        fsr_calibration=meta["fsr_calibration"], d_z=meta["d_z"],
        data_digest=meta["data_digest"], metrics=meta["metrics"], extra=meta["extra"],
        description=meta["description"], signal_schema=schema.to_dict(),
        base_context=meta["base_context"], created_at=now, created_by=created_by,
        artifacts=stored)
    session.add(row)
    session.flush()
    session.refresh(row)
    log.info("registered %s@%d by %s", name, version, created_by)
    return to_entity(row)


def _version_row(session: Session, name: str, ref: str | int | None) -> ModelVersionRow:
    model = _model_row(session, name)
    query = select(ModelVersionRow).where(ModelVersionRow.model_id == model.id)
    if ref is None:
        # The version policy: an unversioned reference follows the production alias, so
        # registering a version (with any other alias, or none) never changes what it gets.
        pinned = session.scalar(select(ModelAliasRow.version).where(
            ModelAliasRow.model_id == model.id, ModelAliasRow.alias == PRODUCTION))
        if pinned is not None:
            return session.scalars(query.where(ModelVersionRow.version == pinned)).one()
    if ref is None or ref == LATEST:
        row = session.scalar(query.where(ModelVersionRow.status == "ready")
                             .order_by(ModelVersionRow.version.desc()).limit(1))
        if row is None:
            raise NotFoundError(f"model {name!r} has no version in status 'ready'", name=name)
        return row
    if isinstance(ref, int) or (ref.isascii() and ref.isdigit()):  # not '²' nor '٣'
        row = session.scalar(query.where(ModelVersionRow.version == int(ref)))
        if row is None:
            raise NotFoundError(
                f"model {name!r} has no version {ref} (latest is {model.latest_version})",
                name=name, version=int(ref))
        return row
    alias = session.scalar(select(ModelAliasRow).where(
        ModelAliasRow.model_id == model.id, ModelAliasRow.alias == ref))
    if alias is None:
        raise NotFoundError(f"model {name!r} has no alias {ref!r}", name=name, alias=ref)
    return session.scalars(query.where(ModelVersionRow.version == alias.version)).one()


def get_model_version(*, session: Session, name: str,
                      ref: str | int | None = None) -> ModelVersion:
    """Return a version by number or alias; ref None: @production, else the newest ready.

    ``latest`` always names the newest ready version.
    """
    row = _version_row(session, name, ref)
    return to_entity(row, _aliases_of(session, row), _tags_of(session, row))


def resolve_model(*, session: Session, ref: str) -> ModelVersion:
    """Return the version a reference like ``name``, ``name@3`` or ``name@alias`` names."""
    name, rest = parse_model_ref(ref)
    return get_model_version(session=session, name=name, ref=rest)


def get_model_version_by_id(*, session: Session, model_version_id: int) -> ModelVersion:
    """Return a version by its database id."""
    row = session.get(ModelVersionRow, model_version_id)
    if row is None:
        raise NotFoundError(f"no model version with id {model_version_id}",
                            model_version_id=model_version_id)
    return to_entity(row, _aliases_of(session, row), _tags_of(session, row))


def list_models(*, session: Session) -> list[RegisteredModel]:
    """Return every registered model name with its latest version and aliases."""
    models = session.scalars(select(RegisteredModelRow).order_by(RegisteredModelRow.name))
    out = []
    for m in models:
        aliases = session.execute(select(ModelAliasRow.alias, ModelAliasRow.version)
                                  .where(ModelAliasRow.model_id == m.id)
                                  .order_by(ModelAliasRow.alias)).all()
        out.append(RegisteredModel(id=m.id, name=m.name, latest_version=m.latest_version,
                                   aliases={a: v for a, v in aliases}, created_at=m.created_at))
    return out


def list_versions(*, session: Session, name: str) -> list[ModelVersion]:
    """Return every version of a model, oldest first."""
    model = _model_row(session, name)
    rows = list(session.scalars(select(ModelVersionRow)
                                .where(ModelVersionRow.model_id == model.id)
                                .order_by(ModelVersionRow.version)))
    tags = tags_of(session, ModelVersionTagRow.model_version_id, ModelVersionTagRow,
                   [r.id for r in rows])
    return [to_entity(r, _aliases_of(session, r), tags[r.id]) for r in rows]


def set_version_status(*, session: Session, name: str, version: int,
                       status: VersionStatus) -> ModelVersion:
    """Mark a version ready or archived (archived versions are not 'latest')."""
    row = _version_row(session, name, version)
    row.status = status
    session.flush()
    return to_entity(row, _aliases_of(session, row), _tags_of(session, row))


def count_versions(*, session: Session) -> int:
    """Return how many versions are registered over all models."""
    return int(session.scalar(select(func.count()).select_from(ModelVersionRow)) or 0)
