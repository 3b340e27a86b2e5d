"""Shared pieces of the API key tests: the key factory's type and stored rows made to order."""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime

from registry.db import Database
from registry.keys.orm import ApiKeyRow
from registry.keys.service import ApiKey, hash_token

#: ``new_key(*scopes, name=...)`` creates a key and returns (key, token).
NewKey = Callable[..., tuple[ApiKey, str]]


def store_row(db: Database, key_id: str, created_at: datetime, *,
              revoked_at: datetime | None = None) -> None:
    """Store a key row with a chosen id and times (to order and filter listings)."""
    with db.write() as s:
        s.add(ApiKeyRow(id=key_id, name=f"key {key_id}", token_hash=hash_token(key_id),
                        scopes=["read"], created_at=created_at, created_by="tests",
                        revoked_at=revoked_at))
