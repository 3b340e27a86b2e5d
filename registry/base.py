"""The declarative base shared by every table: naming convention and column types."""

from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Any, ClassVar

from sqlalchemy import JSON, DateTime, MetaData
from sqlalchemy.engine import Dialect
from sqlalchemy.orm import DeclarativeBase
from sqlalchemy.types import TypeDecorator

from registry.errors import InvalidError

# Deterministic constraint names, so migrations can drop and alter them on every backend.
NAMING_CONVENTION = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_N_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

SHA256_RE = re.compile(r"^[0-9a-f]{64}$")
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
KEY_RE = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC timestamp on every backend (SQLite stores it naive)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime given to a UTC column; pass an aware datetime")
        value = value.astimezone(UTC)
        # SQLite has no time zones: store naive UTC so values sort as text correctly.
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class Base(DeclarativeBase):
    """Declarative base; its metadata is what Alembic compares migrations against."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map: ClassVar[dict[Any, Any]] = {
        datetime: UTCDateTime(),
        dict[str, Any]: JSON(),
        list[Any]: JSON(),
        list[float]: JSON(),
        list[str]: JSON(),
    }


def utcnow() -> datetime:
    """Return the current time, timezone-aware UTC."""
    return datetime.now(UTC)


def check_name(value: str, *, what: str) -> str:
    """Return a model/alias name unchanged or raise InvalidError saying what is allowed."""
    if not NAME_RE.match(value):
        raise InvalidError(
            f"invalid {what} {value!r}: use 1-128 letters, digits, '.', '_' or '-', "
            "starting with a letter or digit", field=what, value=value)
    return value


def check_key(value: str, *, what: str) -> str:
    """Return a surface/tool name unchanged or raise InvalidError saying what is allowed."""
    if not KEY_RE.match(value):
        raise InvalidError(
            f"invalid {what} {value!r}: use 1-64 lowercase letters, digits, '_' or '-'",
            field=what, value=value)
    return value


def check_sha256(value: str, *, what: str = "sha256") -> str:
    """Return a lowercase hex sha256 unchanged or raise InvalidError."""
    if not SHA256_RE.match(value):
        raise InvalidError(
            f"invalid {what} {value!r}: expected 64 lowercase hexadecimal characters",
            field=what, value=value)
    return value
