"""Served versions of two signal schemas, registered from stand-in artifact sets: the OIP
parser and metadata need a version and the data plane, not a trained model, and the HTTP
tests of malformed requests are refused before any model is loaded."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from fastapi import FastAPI

from app.background import running
from app.main import create_app
from app.serving.dataplane import DataPlane
from registry.artifacts import LocalArtifactStore
from registry.config import sqlite_url
from registry.db import Database
from registry.services import Bundle, ModelVersion, Registry
from tests.app.conftest import make_settings
from tests.registry.factories import RIG, write_bundle

#: The rig version's regime z₀ stands for.
RIG_BASE = {"instrument": "Tool_A", "condition": "Base"}


@dataclass(frozen=True)
class Registered:
    """An app (not started) and the versions its data plane serves."""

    app: FastAPI
    plane: DataPlane
    swab: ModelVersion  # swab@1 (production, tagged owner=lab): 24 channels, T ≥ 64
    rig: ModelVersion  # rig@1: the 3-channel RIG schema of tests/registry/factories.py


@pytest.fixture(scope="module")
def registered(tmp_path_factory: pytest.TempPathFactory,
               sqlite_template: Path) -> Iterator[Registered]:
    """Register ``swab@1`` and ``rig@1`` in a database of the module's own."""
    root = tmp_path_factory.mktemp("serving")
    shutil.copy(sqlite_template, root / "tipforce.db")
    db = Database.from_url(sqlite_url(root / "tipforce.db"))
    settings = make_settings(root, db)
    registry = Registry(db, LocalArtifactStore(settings.registry.artifacts_dir))
    registry.register_version(name="swab", bundle=Bundle.from_dir(write_bundle(root / "swab")),
                              created_by="tests", alias="production")
    registry.set_version_tag(name="swab", version=1, key="owner", value="lab", set_by="tests")
    rig = write_bundle(root / "rig", schema=RIG, base_context=RIG_BASE, window=20, d_z=3)
    registry.register_version(name="rig", bundle=Bundle.from_dir(rig), created_by="tests")
    app = create_app(settings, db=db)
    plane: DataPlane = app.state.services.dataplane
    yield Registered(app=app, plane=plane, swab=plane.version("swab"), rig=plane.version("rig"))
    db.dispose()


@pytest.fixture(scope="module")
def swab(registered: Registered) -> ModelVersion:
    """Return swab@1."""
    return registered.swab


@pytest.fixture(scope="module")
def http(registered: Registered) -> Iterator[httpx.Client]:
    """Serve the module's app; yield a client of it."""
    with running(registered.app) as url, httpx.Client(base_url=url, timeout=60) as client:
        yield client
