"""Fixtures of the context bank's tests: a swab version and a rig version (two labels)."""

from __future__ import annotations

from pathlib import Path

import pytest

from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.models.entities import ModelVersion

from ..factories import RIG, make_version, register_bundle, write_bundle


@pytest.fixture
def version(db: Database, store: LocalArtifactStore) -> ModelVersion:
    """Return a registered swab version (d_z = 4; labels surface and tool)."""
    return make_version(db, store)


@pytest.fixture
def rig(db: Database, store: LocalArtifactStore, tmp_path: Path) -> ModelVersion:
    """Return a registered rig version (labels instrument and condition, in that order)."""
    return register_bundle(db, store, write_bundle(tmp_path / "rig", schema=RIG))
