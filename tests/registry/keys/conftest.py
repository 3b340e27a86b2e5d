"""Set-up for the API key tests: a factory for keys in the per-test database."""

from __future__ import annotations

import pytest

from registry.db import Database
from registry.keys.service import ApiKey, create_api_key
from tests.registry.keys.builders import NewKey


@pytest.fixture
def new_key(db: Database) -> NewKey:
    """Return a function creating a key with the given scopes; it returns (key, token)."""

    def make(*scopes: str, name: str = "lab pc") -> tuple[ApiKey, str]:
        with db.write() as s:
            return create_api_key(session=s, name=name, scopes=list(scopes),
                                  created_by="tests")

    return make
