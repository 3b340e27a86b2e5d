"""Creating a key checks its name and scopes; scopes are stored deduplicated, in nesting order."""

from __future__ import annotations

import pytest

from registry.db import Database
from registry.errors import InvalidError
from registry.keys.service import list_api_keys
from tests.registry.keys.builders import NewKey


@pytest.mark.parametrize(("given", "stored"), [
    (["admin", "read"], ("read", "admin")),
    (["write", "read", "write"], ("read", "write")),
    (["admin", "write", "read", "admin"], ("read", "write", "admin")),
    (["read", "read"], ("read",)),
])
def test_scopes_are_deduplicated_and_kept_in_nesting_order(
        db: Database, new_key: NewKey, given: list[str], stored: tuple[str, ...]) -> None:
    key, _token = new_key(*given)
    assert key.scopes == stored
    with db.read() as s:
        assert [k.scopes for k in list_api_keys(session=s)] == [stored]


@pytest.mark.parametrize("scopes", [["root"], ["read", "Write"]])
def test_an_unknown_scope_is_named_with_the_ones_allowed(
        new_key: NewKey, scopes: list[str]) -> None:
    with pytest.raises(InvalidError) as err:
        new_key(*scopes)
    bad = scopes[-1]
    assert err.value.code == "invalid"
    assert err.value.details == {"scope": bad}
    assert f"unknown scope {bad!r}" in err.value.message
    assert "expected one of read, write, admin" in err.value.message


def test_a_key_without_scopes_is_refused_saying_one_is_needed(new_key: NewKey) -> None:
    with pytest.raises(InvalidError, match=r"^give at least one scope") as err:
        new_key()
    assert "read, write or admin" in err.value.message


@pytest.mark.parametrize("name", ["", " ", "\t\n"])
def test_a_blank_name_is_refused_saying_a_name_is_needed(new_key: NewKey, name: str) -> None:
    with pytest.raises(InvalidError, match=r"^an API key needs a name") as err:
        new_key("read", name=name)
    assert err.value.code == "invalid"


def test_a_name_is_stripped_and_cut_to_the_128_characters_stored(
        db: Database, new_key: NewKey) -> None:
    long = "r" * 127 + "xyz"
    short, _ = new_key("read", name="  robot cell 3 \n")
    cut, _ = new_key("read", name=f" {long} ")
    assert short.name == "robot cell 3"
    assert cut.name == long[:128]
    with db.read() as s:
        assert {k.name for k in list_api_keys(session=s)} == {long[:128], "robot cell 3"}
