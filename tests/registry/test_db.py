"""Engine set-up: SQLite pragmas, write/read sessions, and no torch on the serving path."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy import text

from registry.config import sqlite_url
from registry.db import SQLITE_BUSY_TIMEOUT_MS, Database


def test_sqlite_enables_foreign_keys_wal_and_a_busy_timeout(tmp_path: Path) -> None:
    db = Database.from_url(sqlite_url(tmp_path / "x.db"))
    try:
        with db.read() as s:
            assert s.execute(text("PRAGMA foreign_keys")).scalar_one() == 1
            assert s.execute(text("PRAGMA journal_mode")).scalar_one() == "wal"
            assert s.execute(text("PRAGMA busy_timeout")).scalar_one() == SQLITE_BUSY_TIMEOUT_MS
    finally:
        db.dispose()


def test_write_commits_and_read_rolls_back(db: Database) -> None:
    with db.write() as s:
        s.execute(text("CREATE TABLE scratch (x INTEGER)"))
        s.execute(text("INSERT INTO scratch VALUES (1)"))
    with db.read() as s:
        s.execute(text("INSERT INTO scratch VALUES (2)"))

    def insert_then_fail() -> None:
        with db.write() as s:
            s.execute(text("INSERT INTO scratch VALUES (3)"))
            raise RuntimeError("abort")

    with pytest.raises(RuntimeError):
        insert_then_fail()
    with db.read() as s:
        assert s.execute(text("SELECT x FROM scratch")).scalars().all() == [1]


def test_the_registry_imports_neither_torch_nor_onnxruntime() -> None:
    code = ("import sys, registry.services, registry.cli, registry.migrate; "
            "bad = [m for m in ('torch', 'onnxruntime') if m in sys.modules]; "
            "sys.exit(f'imported {bad}' if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=False)
    assert result.returncode == 0, result.stderr


def test_in_memory_sqlite_needs_no_directory(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    db = Database.from_url("sqlite://")
    try:
        with db.read() as s:
            assert s.execute(text("SELECT 1")).scalar_one() == 1
    finally:
        db.dispose()
    assert list(tmp_path.iterdir()) == []
