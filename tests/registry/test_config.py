"""Data directory and database URL defaults, and their environment overrides."""

from __future__ import annotations

from pathlib import Path

import pytest

from registry.config import RegistryConfig, default_database_url, normalise_url


def test_environment_overrides(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("TIPFORCE_DATABASE_URL", raising=False)
    cfg = RegistryConfig.from_env()
    assert cfg.data_dir == tmp_path
    assert cfg.database_url == f"sqlite:///{tmp_path.resolve()}/tipforce.db"
    assert cfg.artifacts_dir == tmp_path / "artifacts"
    monkeypatch.setenv("TIPFORCE_DATABASE_URL", "postgresql://u@h/db")
    assert default_database_url() == "postgresql+psycopg://u@h/db"


def test_default_data_dir_is_per_user(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("TIPFORCE_DATA_DIR", raising=False)
    assert "tipforce" in str(RegistryConfig.from_env().data_dir)


def test_other_urls_are_kept() -> None:
    assert normalise_url("sqlite:///x.db") == "sqlite:///x.db"
    assert normalise_url("postgresql+psycopg://a/b") == "postgresql+psycopg://a/b"
