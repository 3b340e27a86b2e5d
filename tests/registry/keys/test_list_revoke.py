"""Keys are listed oldest first (ties by id), optionally active only; revoking names the key."""

from __future__ import annotations

from datetime import UTC, datetime

import pytest

from registry.db import Database
from registry.errors import ConflictError, NotFoundError
from registry.keys.service import list_api_keys, revoke_api_key
from tests.registry.keys.builders import NewKey, store_row

T1, T2, T3 = (datetime(2026, 12, 24, 9, m, tzinfo=UTC) for m in (1, 2, 3))


def test_keys_are_listed_oldest_first_then_by_id(db: Database) -> None:
    # Stored so that neither insertion order nor id order alone gives the listing.
    for key_id, at in (("0c", T1), ("0a", T3), ("0f", T2), ("0b", T1), ("0e", T2)):
        store_row(db, key_id, at)
    with db.read() as s:
        assert [k.id for k in list_api_keys(session=s)] == ["0b", "0c", "0e", "0f", "0a"]


def test_active_only_leaves_out_revoked_keys_and_keeps_the_order(db: Database) -> None:
    store_row(db, "0d", T2)
    store_row(db, "0a", T3)
    store_row(db, "0c", T1, revoked_at=T2)
    store_row(db, "0b", T2)
    with db.read() as s:
        assert [k.id for k in list_api_keys(session=s, include_revoked=False)] == [
            "0b", "0d", "0a"]
        assert [k.active for k in list_api_keys(session=s)] == [False, True, True, True]


def test_revoking_marks_only_that_key_and_keeps_its_record(
        db: Database, new_key: NewKey) -> None:
    key, _ = new_key("write", name="bench")
    other, _ = new_key("read")
    with db.write() as s:
        revoked = revoke_api_key(session=s, key_id=key.id)
    assert revoked.revoked_at is not None
    assert not revoked.active
    assert revoked.model_copy(update={"revoked_at": None}) == key
    with db.read() as s:
        assert list_api_keys(session=s, include_revoked=False) == [other]


def test_revoking_an_unknown_id_is_not_found_naming_the_id(db: Database) -> None:
    with db.write() as s, pytest.raises(NotFoundError) as err:
        revoke_api_key(session=s, key_id="0123abcd")
    assert err.value.code == "not_found"
    assert err.value.details == {"key_id": "0123abcd"}
    assert "no API key with id '0123abcd'" in err.value.message


def test_revoking_twice_is_a_conflict_naming_the_key(db: Database, new_key: NewKey) -> None:
    key, _ = new_key("read")
    with db.write() as s:
        revoke_api_key(session=s, key_id=key.id)
    with db.write() as s, pytest.raises(ConflictError) as err:
        revoke_api_key(session=s, key_id=key.id)
    assert err.value.code == "conflict"
    assert err.value.details == {"key_id": key.id}
    assert f"API key {key.id} is already revoked" in err.value.message
