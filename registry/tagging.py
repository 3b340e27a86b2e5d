"""Tags on versions and contexts (as MLflow tags model versions): the shared rules.

A tag is metadata for people and scripts (``validated_by``, ``dataset``, ``ticket``); it
changes nothing that is served. Setting a key again replaces its value; the row says who
set it last and when.
"""

from __future__ import annotations

import re
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import InstrumentedAttribute, Session

from registry.base import utcnow
from registry.db import insert_ignore
from registry.errors import InvalidError, NotFoundError

#: MLflow's limits: keys of up to 250 characters, values of up to 5,000.
TAG_KEY_RE = re.compile(r"^[A-Za-z0-9_.\-/ ]{1,250}$")
MAX_TAG_VALUE = 5000


def check_tag(key: str, value: str | None = None) -> None:
    """Raise InvalidError unless the key (and value) are a valid tag."""
    if not TAG_KEY_RE.match(key) or key.strip() != key:
        raise InvalidError(f"invalid tag key {key!r}: use 1-250 letters, digits, '_', '-', "
                           "'.', '/' or inner spaces", field="key", key=key)
    if value is not None and len(value) > MAX_TAG_VALUE:
        raise InvalidError(f"tag {key!r}: the value has {len(value)} characters; at most "
                           f"{MAX_TAG_VALUE}", field="value", key=key)


def tags_of(session: Session, owner: InstrumentedAttribute[int], row: type[Any],
            ids: list[int]) -> dict[int, dict[str, str]]:
    """Return the tags of each owner id (a version's or a context's), sorted by key."""
    out: dict[int, dict[str, str]] = {i: {} for i in ids}
    if not ids:
        return out
    found = session.execute(select(owner, row.key, row.value).where(owner.in_(ids))
                            .order_by(owner, row.key))
    for oid, key, value in found:
        out[oid][key] = value
    return out


def put_tag(session: Session, row: type[Any], owner: str, owner_id: int, key: str,
            value: str, by: str) -> None:
    """Set a tag on one owner row (insert, or replace the value)."""
    check_tag(key, value)
    now = utcnow()
    insert_ignore(session, row.__table__, {owner: owner_id, "key": key, "value": value,
                                           "updated_at": now, "updated_by": by},
                  (owner, "key"))
    tag = session.scalar(select(row).where(getattr(row, owner) == owner_id, row.key == key))
    tag.value, tag.updated_at, tag.updated_by = value, now, by
    session.flush()


def drop_tag(session: Session, row: type[Any], owner: str, owner_id: int, key: str,
             what: str) -> None:
    """Delete a tag, or raise NotFoundError naming the owner."""
    done = session.execute(delete(row).where(getattr(row, owner) == owner_id, row.key == key)
                           .execution_options(synchronize_session=False))
    if not getattr(done, "rowcount", 0):
        raise NotFoundError(f"{what} has no tag {key!r}", key=key)
