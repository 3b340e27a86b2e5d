"""gated adaptation: jobs may end 'rejected'; revisions keep the gate's validation figures

Revision ID: b7d2e4f1a903
Revises: 3c5e8a1f9b20
Create Date: 2026-12-16 22:30:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = 'b7d2e4f1a903'
down_revision: str | None = '3c5e8a1f9b20'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_STATES = ('queued', 'running', 'succeeded', 'failed', 'cancelled')
NEW_STATES = ('queued', 'running', 'succeeded', 'rejected', 'failed', 'cancelled')
OLD_FINAL = ('succeeded', 'failed', 'cancelled')
NEW_FINAL = ('succeeded', 'rejected', 'failed', 'cancelled')


def _in(values: tuple[str, ...]) -> str:
    return ', '.join(f"'{v}'" for v in values)


def _states(states: tuple[str, ...], final: tuple[str, ...]) -> None:
    # SQLite cannot alter a CHECK constraint: batch mode rebuilds the table (registry.migrate
    # turns foreign keys off around it, so context_revisions.job_id is left alone).
    with op.batch_alter_table('adaptation_jobs', schema=None) as batch_op:
        batch_op.drop_constraint(op.f('ck_adaptation_jobs_state_valid'), type_='check')
        batch_op.drop_constraint(op.f('ck_adaptation_jobs_finished_when_final'), type_='check')
        batch_op.create_check_constraint(op.f('ck_adaptation_jobs_state_valid'),
                                         f"state IN ({_in(states)})")
        batch_op.create_check_constraint(
            op.f('ck_adaptation_jobs_finished_when_final'),
            f"(state IN ({_in(final)})) = (finished_at IS NOT NULL)")


def upgrade() -> None:
    _states(NEW_STATES, NEW_FINAL)
    # A plain ADD COLUMN (no table rebuild): the append-only triggers stay in place.
    op.add_column('context_revisions', sa.Column('validation', sa.JSON(), nullable=True))


def downgrade() -> None:
    # Rejected jobs have no place in the old schema: record them as failed, with why.
    op.execute("UPDATE adaptation_jobs SET state = 'failed', "
               "error = 'rejected by the validation gate (downgraded)' "
               "WHERE state = 'rejected'")
    _states(OLD_STATES, OLD_FINAL)
    # SQLite ≥ 3.35 drops a column in place; the append-only triggers do not name it.
    op.drop_column('context_revisions', 'validation')
