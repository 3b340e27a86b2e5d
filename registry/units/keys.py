"""The units of work on API keys: create, verify, list and revoke."""

from __future__ import annotations

from collections.abc import Iterable

from registry.keys.service import (
    ApiKey,
    Scope,
    create_api_key,
    list_api_keys,
    revoke_api_key,
    verify_api_key,
)
from registry.units.base import UnitOfWork


class KeyUnits(UnitOfWork):
    """Create, verify, list and revoke API keys."""

    def create_api_key(self, *, name: str, scopes: Iterable[str],
                       created_by: str) -> tuple[ApiKey, str]:
        """Create a key; return it with its token (shown once)."""
        with self._write("keys") as session:
            return create_api_key(session=session, name=name, scopes=scopes,
                                  created_by=created_by)

    def verify_api_key(self, token: str, scope: Scope | None = None) -> ApiKey:
        """Return the key a token belongs to; raise unless valid, active (and scoped)."""
        with self._read() as session:
            return verify_api_key(session=session, token=token, scope=scope)

    def list_api_keys(self, *, include_revoked: bool = True) -> list[ApiKey]:
        """Return API keys, oldest first."""
        with self._read() as session:
            return list_api_keys(session=session, include_revoked=include_revoked)

    def revoke_api_key(self, key_id: str) -> ApiKey:
        """Revoke a key; later requests with its token are refused."""
        with self._write("keys") as session:
            return revoke_api_key(session=session, key_id=key_id)
