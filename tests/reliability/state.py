"""A snapshot of everything the service stores: every row of every table, every file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import inspect, text

from registry.db import Database

#: Columns a read touches (key use time); everything else must not move on a refused request.
VOLATILE = {"last_used_at"}


def rows(db: Database) -> dict[str, list[tuple[Any, ...]]]:
    """Return each table's rows (sorted, volatile columns dropped)."""
    out: dict[str, list[tuple[Any, ...]]] = {}
    with db.engine.connect() as conn:
        for table in sorted(inspect(conn).get_table_names()):
            if table == "alembic_version":
                continue
            cols = [c["name"] for c in inspect(conn).get_columns(table)
                    if c["name"] not in VOLATILE]
            quoted = ", ".join(f'"{c}"' for c in cols)
            result = conn.execute(text(f'SELECT {quoted} FROM "{table}"'))
            out[table] = sorted((tuple(r) for r in result), key=repr)
    return out


def files(root: Path) -> dict[str, int]:
    """Return every file under ``root`` (relative path → size)."""
    return {str(p.relative_to(root)): p.stat().st_size for p in sorted(root.rglob("*"))
            if p.is_file()}


def snapshot(db: Database, root: Path) -> dict[str, Any]:
    """Return the stored state: database rows and the files under the data directory."""
    stored = {k: v for k, v in files(root).items()
              if not k.startswith("model-cache") and not k.endswith((".db-wal", ".db-shm"))}
    return {"rows": rows(db), "files": stored}
