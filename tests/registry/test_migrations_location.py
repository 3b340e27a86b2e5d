"""The registry finds its Alembic revisions without importing them (no arrow up)."""

from __future__ import annotations

import subprocess
import sys


def test_the_migrations_are_found_without_importing_them() -> None:
    # registry → migrations would be an arrow back up (their env.py imports the registry).
    code = ("import sys; from registry import migrate; d = migrate.migrations_dir(); "
            "assert (d / 'env.py').is_file(), d; "
            "assert 'migrations' not in sys.modules, 'migrations was imported'")
    subprocess.run([sys.executable, "-c", code], check=True)
