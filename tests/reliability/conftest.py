"""Fixtures of the reliability tests: the API tests' backbone and databases, small limits."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from app.background import running
from app.main import create_app
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from tests.app.conftest import (  # noqa: F401 - fixtures shared with the API tests
    Env,
    _keys,
    backbone_dir,
    database,
    make_settings,
    register_tiny,
    rig_backbone_dir,
    sqlite_template,
)

#: Small enough that an over-limit upload is cheap to send, large enough for a 600-row CSV.
MAX_REQUEST_BYTES = 1_000_000


@pytest.fixture
def renv(database: Database, tmp_path: Path, backbone_dir: Path) -> Iterator[Env]:  # noqa: F811
    """Yield a served app with the tiny model, three keys and a 1 MB request limit."""
    settings = make_settings(tmp_path, database, max_request_bytes=MAX_REQUEST_BYTES)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    keys = _keys(database)
    app = create_app(settings, db=database)
    with running(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        yield Env(app=app, client=client, url=url, db=database, settings=settings,
                  admin=keys["admin"], writer=keys["write"], reader=keys["read"])
