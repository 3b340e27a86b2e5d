"""Where the registry keeps its data: the data directory, the database URL, artifacts.

The app's pydantic settings reuse these defaults so the CLI and the server agree.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

APP_NAME = "tipforce"
DATA_DIR_ENV = "TIPFORCE_DATA_DIR"
DATABASE_URL_ENV = "TIPFORCE_DATABASE_URL"
DB_FILENAME = "tipforce.db"


def default_data_dir() -> Path:
    """Return ``$TIPFORCE_DATA_DIR`` or the per-user data directory (platformdirs)."""
    override = os.environ.get(DATA_DIR_ENV)
    if override:
        return Path(override).expanduser()
    import platformdirs

    return Path(platformdirs.user_data_dir(APP_NAME, appauthor=False))


def sqlite_url(path: Path) -> str:
    """Return the SQLAlchemy URL of a SQLite file."""
    return f"sqlite:///{path.expanduser().resolve()}"


def normalise_url(url: str) -> str:
    """Return the URL with the driver the project installs (psycopg 3 for PostgreSQL)."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix):]
    return url


def default_database_url(data_dir: Path | None = None) -> str:
    """Return ``$TIPFORCE_DATABASE_URL`` or a SQLite file inside the data directory."""
    url = os.environ.get(DATABASE_URL_ENV)
    if url:
        return normalise_url(url)
    return sqlite_url((data_dir or default_data_dir()) / DB_FILENAME)


@dataclass(frozen=True)
class RegistryConfig:
    """Locations of the registry's database and artifact store."""

    data_dir: Path
    database_url: str

    @property
    def artifacts_dir(self) -> Path:
        """Return the content-addressed artifact directory (ONNX files, support trials)."""
        return self.data_dir / "artifacts"

    @classmethod
    def from_env(cls) -> RegistryConfig:
        """Build the configuration from the environment and its defaults."""
        data_dir = default_data_dir()
        return cls(data_dir=data_dir, database_url=default_database_url(data_dir))
