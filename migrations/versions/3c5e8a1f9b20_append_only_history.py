"""append-only history: alias moves and context revisions can be added, never changed

Revision ID: 3c5e8a1f9b20
Revises: fd85f4be4451
Create Date: 2026-12-13 19:25:00
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = '3c5e8a1f9b20'
down_revision: str | None = 'fd85f4be4451'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = ('alias_events', 'context_revisions')
MESSAGE = 'is append-only: record a new row instead of changing history'


def upgrade() -> None:
    if op.get_bind().dialect.name == 'sqlite':
        for table in TABLES:
            for event in ('UPDATE', 'DELETE'):
                op.execute(
                    f"CREATE TRIGGER {table}_no_{event.lower()} BEFORE {event} ON {table} "
                    f"BEGIN SELECT RAISE(ABORT, '{table} {MESSAGE}'); END")
        return
    # SQLSTATE 23000 so drivers report it as an integrity error, like SQLite's ABORT.
    op.execute(
        "CREATE FUNCTION tipforce_append_only() RETURNS trigger LANGUAGE plpgsql AS $$ "
        f"BEGIN RAISE EXCEPTION '% {MESSAGE}', TG_TABLE_NAME "
        "USING ERRCODE = 'integrity_constraint_violation'; END $$")
    for table in TABLES:
        op.execute(
            f"CREATE TRIGGER {table}_append_only BEFORE UPDATE OR DELETE ON {table} "
            "FOR EACH ROW EXECUTE FUNCTION tipforce_append_only()")


def downgrade() -> None:
    if op.get_bind().dialect.name == 'sqlite':
        for table in TABLES:
            for event in ('update', 'delete'):
                op.execute(f"DROP TRIGGER {table}_no_{event}")
        return
    for table in TABLES:
        op.execute(f"DROP TRIGGER {table}_append_only ON {table}")
    op.execute("DROP FUNCTION tipforce_append_only()")
