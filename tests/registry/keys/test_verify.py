"""A refused token says which key and why: unknown, revoked, or missing a scope (which one)."""

from __future__ import annotations

import pytest

from registry.db import Database
from registry.errors import AuthenticationError, PermissionDeniedError
from registry.keys.service import revoke_api_key, verify_api_key
from tests.registry.keys.builders import NewKey


def test_an_unknown_id_is_refused_pointing_to_keys_create(db: Database) -> None:
    with db.read() as s, pytest.raises(AuthenticationError) as err:
        verify_api_key(session=s, token="tfk_0123456789ab_secret")
    assert err.value.message.startswith("unknown API key")
    assert "`tipforce keys create`" in err.value.message
    assert err.value.details == {}


def test_a_wrong_secret_is_refused_like_an_unknown_id(db: Database, new_key: NewKey) -> None:
    key, token = new_key("admin")
    with db.read() as s, pytest.raises(AuthenticationError, match=r"^unknown API key") as err:
        verify_api_key(session=s, token=f"tfk_{key.id}_not-the-secret")
    assert err.value.details == {}
    assert token not in err.value.message


def test_a_revoked_key_is_refused_naming_the_key(db: Database, new_key: NewKey) -> None:
    key, token = new_key("read", name="old laptop")
    with db.write() as s:
        revoke_api_key(session=s, key_id=key.id)
    with db.read() as s, pytest.raises(AuthenticationError) as err:
        verify_api_key(session=s, token=token, scope="read")
    assert err.value.code == "unauthorized"
    assert err.value.details == {"key_id": key.id}
    assert f"API key {key.id} (old laptop) was revoked" in err.value.message


@pytest.mark.parametrize(("scopes", "needed", "listed"), [
    (["read"], "write", "read"),
    (["read", "write"], "admin", "read, write"),
])
def test_a_missing_scope_is_refused_naming_the_key_its_scopes_and_the_need(
        db: Database, new_key: NewKey, scopes: list[str], needed: str, listed: str) -> None:
    key, token = new_key(*scopes, name="ci")
    with db.read() as s, pytest.raises(PermissionDeniedError) as err:
        verify_api_key(session=s, token=token, scope=needed)  # type: ignore[arg-type]
    assert err.value.code == "forbidden"
    assert err.value.details == {"key_id": key.id, "needed": needed}
    assert f"API key {key.id} (ci) has scopes {listed}; this needs {needed!r}" in (
        err.value.message)


def test_a_key_without_a_scope_asked_verifies_whatever_its_scopes(
        db: Database, new_key: NewKey) -> None:
    key, token = new_key("read")
    with db.read() as s:
        assert verify_api_key(session=s, token=token) == key
