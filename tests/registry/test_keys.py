"""API keys are stored hashed, checked with their scopes, and revocable."""

from __future__ import annotations

import hashlib
import string

import pytest
from hypothesis import given
from hypothesis import strategies as st
from sqlalchemy import select

from registry.db import Database
from registry.errors import (
    AuthenticationError,
    ConflictError,
    InvalidError,
    PermissionDeniedError,
)
from registry.keys.orm import ApiKeyRow
from registry.keys.service import (
    create_api_key,
    list_api_keys,
    parse_token,
    revoke_api_key,
    verify_api_key,
)


def test_only_the_hash_is_stored_and_the_token_verifies(db: Database) -> None:
    with db.write() as s:
        key, token = create_api_key(session=s, name="lab pc", scopes=["write"], created_by="a")
    with db.read() as s:
        stored = s.scalar(select(ApiKeyRow.token_hash).where(ApiKeyRow.id == key.id))
        assert stored == hashlib.sha256(token.encode()).hexdigest()
        assert token not in str(s.scalars(select(ApiKeyRow)).all()[0].__dict__)
        assert verify_api_key(session=s, token=token, scope="read").id == key.id
        assert verify_api_key(session=s, token=token, scope="write").scopes == ("write",)
        with pytest.raises(PermissionDeniedError) as err:
            verify_api_key(session=s, token=token, scope="admin")
        assert err.value.code == "forbidden"


@pytest.mark.parametrize("bad", ["", "Bearer x", "tfk_abc", "tfk_000000000000_wrong"])
def test_malformed_or_unknown_tokens_are_refused(db: Database, bad: str) -> None:
    with db.read() as s, pytest.raises(AuthenticationError) as err:
        verify_api_key(session=s, token=bad)
    assert err.value.code == "unauthorized"


def test_a_wrong_secret_for_a_real_id_is_refused(db: Database) -> None:
    with db.write() as s:
        _key, token = create_api_key(session=s, name="x", scopes=["read"], created_by="a")
    with db.read() as s, pytest.raises(AuthenticationError):
        verify_api_key(session=s, token=token[:-2] + "zz")


def test_revoked_keys_stop_working(db: Database) -> None:
    with db.write() as s:
        key, token = create_api_key(session=s, name="x", scopes=["admin"], created_by="a")
    with db.write() as s:
        assert revoke_api_key(session=s, key_id=key.id).revoked_at is not None
    with db.write() as s, pytest.raises(ConflictError):
        revoke_api_key(session=s, key_id=key.id)
    with db.read() as s:
        with pytest.raises(AuthenticationError, match="revoked"):
            verify_api_key(session=s, token=token)
        assert [k.active for k in list_api_keys(session=s)] == [False]
        assert list_api_keys(session=s, include_revoked=False) == []


def test_scopes_and_names_are_validated(db: Database) -> None:
    with db.write() as s:
        with pytest.raises(InvalidError, match="unknown scope"):
            create_api_key(session=s, name="x", scopes=["root"], created_by="a")
        with pytest.raises(InvalidError):
            create_api_key(session=s, name="x", scopes=[], created_by="a")
        with pytest.raises(InvalidError):
            create_api_key(session=s, name=" ", scopes=["read"], created_by="a")


def test_touch_records_last_use(db: Database) -> None:
    from registry.keys.service import touch_api_key

    with db.write() as s:
        key, _token = create_api_key(session=s, name="x", scopes=["read"], created_by="a")
    assert key.last_used_at is None
    with db.write() as s:
        touch_api_key(session=s, key_id=key.id)
    with db.read() as s:
        (back,) = list_api_keys(session=s)
    assert back.last_used_at is not None


_URLSAFE = string.ascii_letters + string.digits + "-_"


@given(key_id=st.text(alphabet="0123456789abcdef", min_size=1, max_size=16),
       secret=st.text(alphabet=_URLSAFE, min_size=1, max_size=64))
def test_token_parsing_survives_every_secret_character(key_id: str, secret: str) -> None:
    # The secret's alphabet (URL-safe base64) contains "_": a token must still split into
    # exactly the id and the whole secret, wherever the underscores fall.
    parts = parse_token(f"tfk_{key_id}_{secret}")
    assert parts == (key_id, secret)


@pytest.mark.parametrize("bad", ["", "tfk", "tfk_", "tfk_abc", "tfk_abc_", "xyz_abc_s",
                                 "tfk__secret", "tfk_ABC_secret", "tfk_a-b_secret"])
def test_malformed_tokens_are_refused(bad: str) -> None:
    with pytest.raises(AuthenticationError, match="malformed API key"):
        parse_token(bad)


def test_created_tokens_parse_back_to_their_id(db: Database) -> None:
    for _ in range(50):
        with db.write() as s:
            key, token = create_api_key(session=s, name="n", scopes=["read"], created_by="t")
        assert parse_token(token).key_id == key.id
