"""The service fixtures of tests/app (a real app, a registered tiny model), reused here."""

from pathlib import Path

import pytest

from tests.app.conftest import backbone_dir, database, env, sqlite_template
from tests.robotio.mistool_rig import PITCH, PITCH_FILES, write_folder


@pytest.fixture
def pitch(tmp_path: Path) -> Path:
    """Return a condition folder of the published layout (four trials, two load levels)."""
    write_folder(tmp_path / "src", PITCH, PITCH_FILES)
    return tmp_path / "src" / PITCH

__all__ = ["backbone_dir", "database", "env", "sqlite_template"]
