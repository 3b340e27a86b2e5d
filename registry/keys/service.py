"""Services for API keys: create (token shown once), verify in constant time, list, revoke.

A token reads ``tfk_<id>_<secret>``; only sha256(token) is stored. The secret has 256 bits
of entropy, so a fast hash is enough (no password stretching needed). Scopes nest:
``admin`` includes ``write``, which includes ``read``.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
from collections.abc import Iterable
from datetime import datetime
from typing import Literal, NamedTuple

from sqlalchemy import select
from sqlalchemy.orm import Session

from registry.base import utcnow
from registry.errors import (
    AuthenticationError,
    ConflictError,
    InvalidError,
    NotFoundError,
    PermissionDeniedError,
)
from registry.keys.orm import ApiKeyRow
from registry.models.entities import Entity

Scope = Literal["read", "write", "admin"]
SCOPES: tuple[Scope, ...] = ("read", "write", "admin")
_IMPLIED: dict[str, frozenset[str]] = {
    "read": frozenset({"read"}),
    "write": frozenset({"read", "write"}),
    "admin": frozenset({"read", "write", "admin"}),
}
PREFIX = "tfk"


class ApiKey(Entity):
    """An API key's public record (never the token)."""

    id: str
    name: str
    scopes: tuple[Scope, ...]
    created_at: datetime
    created_by: str
    last_used_at: datetime | None
    revoked_at: datetime | None

    @property
    def active(self) -> bool:
        """Return whether the key is not revoked."""
        return self.revoked_at is None

    def allows(self, scope: Scope) -> bool:
        """Return whether the key's scopes include (or imply) this scope."""
        return any(scope in _IMPLIED[s] for s in self.scopes)


def hash_token(token: str) -> str:
    """Return the stored form of a token (hex sha256)."""
    return hashlib.sha256(token.encode()).hexdigest()


class TokenParts(NamedTuple):
    """The pieces of a token ``tfk_<id>_<secret>``."""

    key_id: str
    secret: str


def parse_token(token: str) -> TokenParts:
    """Split a token into its key id and secret; raise when it is not ``tfk_<id>_<secret>``.

    The id is hex (no ``_``); the secret is URL-safe base64, whose alphabet includes ``_``
    and ``-``, so the token is split on the first two underscores only, never from the right.
    """
    prefix, sep1, rest = token.partition("_")
    key_id, sep2, secret = rest.partition("_")
    if (prefix != PREFIX or not sep1 or not sep2 or not secret
            or not re.fullmatch(r"[0-9a-f]+", key_id)):
        raise AuthenticationError("malformed API key; expected a token like tfk_<id>_<secret>")
    return TokenParts(key_id, secret)


def _entity(row: ApiKeyRow) -> ApiKey:
    return ApiKey(id=row.id, name=row.name, scopes=tuple(row.scopes),  # type: ignore[arg-type]
                  created_at=row.created_at, created_by=row.created_by,
                  last_used_at=row.last_used_at, revoked_at=row.revoked_at)


def _check_scopes(scopes: Iterable[str]) -> list[Scope]:
    out: list[Scope] = []
    for s in scopes:
        if s not in SCOPES:
            raise InvalidError(f"unknown scope {s!r}; expected one of {', '.join(SCOPES)}",
                               scope=s)
        out.append(s)  # type: ignore[arg-type]
    if not out:
        raise InvalidError("give at least one scope (read, write or admin)")
    return sorted(set(out), key=SCOPES.index)


def create_api_key(*, session: Session, name: str, scopes: Iterable[str],
                   created_by: str) -> tuple[ApiKey, str]:
    """Create a key and return it with its token; the token cannot be recovered later."""
    if not name.strip():
        raise InvalidError("an API key needs a name saying who or what uses it")
    checked = _check_scopes(scopes)
    key_id = secrets.token_hex(6)
    token = f"{PREFIX}_{key_id}_{secrets.token_urlsafe(32)}"
    row = ApiKeyRow(id=key_id, name=name.strip()[:128], token_hash=hash_token(token),
                    scopes=list(checked), created_at=utcnow(), created_by=created_by)
    session.add(row)
    session.flush()
    return _entity(row), token


def verify_api_key(*, session: Session, token: str, scope: Scope | None = None) -> ApiKey:
    """Return the key a token belongs to; raise unless it is valid, active and scoped."""
    row = session.get(ApiKeyRow, parse_token(token).key_id)
    # Compare the hash even for an unknown id so timing does not reveal which ids exist.
    expected = row.token_hash if row is not None else hash_token("")
    if not hmac.compare_digest(hash_token(token), expected) or row is None:
        raise AuthenticationError("unknown API key; create one with `tipforce keys create`")
    if row.revoked_at is not None:
        raise AuthenticationError(f"API key {row.id} ({row.name}) was revoked",
                                  key_id=row.id)
    key = _entity(row)
    if scope is not None and not key.allows(scope):
        raise PermissionDeniedError(
            f"API key {row.id} ({row.name}) has scopes {', '.join(key.scopes)}; this needs "
            f"{scope!r}", key_id=row.id, needed=scope)
    return key


def list_api_keys(*, session: Session, include_revoked: bool = True) -> list[ApiKey]:
    """Return API keys, oldest first."""
    query = select(ApiKeyRow)
    if not include_revoked:
        query = query.where(ApiKeyRow.revoked_at.is_(None))
    return [_entity(r) for r in session.scalars(query.order_by(ApiKeyRow.created_at,
                                                               ApiKeyRow.id))]


def revoke_api_key(*, session: Session, key_id: str) -> ApiKey:
    """Revoke a key; later requests with its token are refused."""
    row = session.scalar(select(ApiKeyRow).where(ApiKeyRow.id == key_id).with_for_update())
    if row is None:
        raise NotFoundError(f"no API key with id {key_id!r}", key_id=key_id)
    if row.revoked_at is not None:
        raise ConflictError(f"API key {key_id} is already revoked", key_id=key_id)
    row.revoked_at = utcnow()
    session.flush()
    return _entity(row)


def touch_api_key(*, session: Session, key_id: str) -> None:
    """Record that a key was used now (callers may throttle this write)."""
    row = session.get(ApiKeyRow, key_id)
    if row is not None:
        row.last_used_at = utcnow()
        session.flush()
