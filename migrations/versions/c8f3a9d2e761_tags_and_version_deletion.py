"""tags and version deletion: tags on versions and contexts; a version can be deleted

Revision ID: c8f3a9d2e761
Revises: e5c1a7d3b942
Create Date: 2027-01-20 10:00:00

New tables model_version_tags and context_tags (one value per key, as MLflow's tags) and
model_version_deletions (who deleted which version when). alias_events loses its foreign
key on the versions, so the history keeps moves to a version since deleted. The
append-only trigger of context_revisions lets a revision be deleted only while its
version's deletion is recorded (in the same transaction); updates stay refused.

The downgrade drops the new tables, removes the alias moves of deleted versions (the old
foreign key would refuse them) and restores the old triggers.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = 'c8f3a9d2e761'
down_revision: str | None = 'e5c1a7d3b942'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

MESSAGE = 'is append-only: record a new row instead of changing history'
FK = 'fk_alias_events_model_id_to_version_model_versions'
#: A revision may go only while its version's deletion is recorded.
BEING_DELETED = (
    "EXISTS (SELECT 1 FROM contexts c "
    "JOIN model_versions v ON v.id = c.model_version_id "
    "JOIN model_version_deletions d ON d.model_id = v.model_id AND d.version = v.version "
    "WHERE c.id = OLD.context_id)")


def _tag_table(name: str, owner: str, parent: str) -> None:
    op.create_table(
        name,
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column(owner, sa.Integer(), nullable=False),
        sa.Column('key', sa.String(length=250), nullable=False),
        sa.Column('value', sa.Text(), nullable=False),
        sa.Column('updated_at', sa.DateTime(timezone=True), nullable=False),
        sa.Column('updated_by', sa.String(length=128), nullable=False),
        sa.ForeignKeyConstraint([owner], [f'{parent}.id'],
                                name=op.f(f'fk_{name}_{owner}_{parent}'), ondelete='CASCADE'),
        sa.PrimaryKeyConstraint('id', name=op.f(f'pk_{name}')),
        sa.UniqueConstraint(owner, 'key', name=op.f(f'uq_{name}_{owner}_key')))


def _sqlite_alias_triggers(create: bool) -> None:
    for event in ('update', 'delete'):
        op.execute(f"DROP TRIGGER IF EXISTS alias_events_no_{event}")
        if create:
            op.execute(f"CREATE TRIGGER alias_events_no_{event} BEFORE {event.upper()} ON "
                       f"alias_events BEGIN SELECT RAISE(ABORT, 'alias_events {MESSAGE}'); END")


def upgrade() -> None:
    _tag_table('model_version_tags', 'model_version_id', 'model_versions')
    _tag_table('context_tags', 'context_id', 'contexts')
    op.create_table(
        'model_version_deletions',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('model_id', sa.Integer(), nullable=False),
        sa.Column('version', sa.Integer(), nullable=False),
        sa.Column('contexts', sa.Integer(), nullable=False),
        sa.Column('jobs', sa.Integer(), nullable=False),
        sa.Column('deleted_at', sa.DateTime(timezone=True), nullable=False),
        sa.Column('deleted_by', sa.String(length=128), nullable=False),
        sa.Column('note', sa.Text(), nullable=False),
        sa.ForeignKeyConstraint(['model_id'], ['registered_models.id'],
                                name=op.f('fk_model_version_deletions_model_id_registered_models'),
                                ondelete='CASCADE'),
        sa.PrimaryKeyConstraint('id', name=op.f('pk_model_version_deletions')),
        sa.UniqueConstraint('model_id', 'version',
                            name=op.f('uq_model_version_deletions_model_id_version')))
    sqlite = op.get_bind().dialect.name == 'sqlite'
    # SQLite rebuilds the table to drop a constraint, and its triggers go with the old one.
    with op.batch_alter_table('alias_events', schema=None) as batch_op:
        batch_op.drop_constraint(op.f(FK), type_='foreignkey')
    if sqlite:
        _sqlite_alias_triggers(create=True)
        op.execute("DROP TRIGGER context_revisions_no_delete")
        op.execute(f"CREATE TRIGGER context_revisions_no_delete BEFORE DELETE ON "
                   f"context_revisions WHEN NOT {BEING_DELETED} "
                   f"BEGIN SELECT RAISE(ABORT, 'context_revisions {MESSAGE}'); END")
        return
    op.execute(
        "CREATE FUNCTION tipforce_revisions_append_only() RETURNS trigger LANGUAGE plpgsql "
        f"AS $$ BEGIN IF TG_OP = 'DELETE' AND {BEING_DELETED} THEN RETURN OLD; END IF; "
        f"RAISE EXCEPTION '% {MESSAGE}', TG_TABLE_NAME "
        "USING ERRCODE = 'integrity_constraint_violation'; END $$")
    op.execute("DROP TRIGGER context_revisions_append_only ON context_revisions")
    op.execute("CREATE TRIGGER context_revisions_append_only BEFORE UPDATE OR DELETE ON "
               "context_revisions FOR EACH ROW EXECUTE FUNCTION tipforce_revisions_append_only()")


def downgrade() -> None:
    sqlite = op.get_bind().dialect.name == 'sqlite'
    dangling = ("DELETE FROM alias_events WHERE to_version IS NOT NULL AND NOT EXISTS "
                "(SELECT 1 FROM model_versions v WHERE v.model_id = alias_events.model_id "
                "AND v.version = alias_events.to_version)")
    if sqlite:
        op.execute("DROP TRIGGER context_revisions_no_delete")
        op.execute(f"CREATE TRIGGER context_revisions_no_delete BEFORE DELETE ON "
                   f"context_revisions BEGIN SELECT RAISE(ABORT, 'context_revisions "
                   f"{MESSAGE}'); END")
        _sqlite_alias_triggers(create=False)
        op.execute(dangling)
    else:
        op.execute("DROP TRIGGER context_revisions_append_only ON context_revisions")
        op.execute("CREATE TRIGGER context_revisions_append_only BEFORE UPDATE OR DELETE ON "
                   "context_revisions FOR EACH ROW EXECUTE FUNCTION tipforce_append_only()")
        op.execute("DROP FUNCTION tipforce_revisions_append_only()")
        op.execute("ALTER TABLE alias_events DISABLE TRIGGER alias_events_append_only")
        op.execute(dangling)
        op.execute("ALTER TABLE alias_events ENABLE TRIGGER alias_events_append_only")
    with op.batch_alter_table('alias_events', schema=None) as batch_op:
        batch_op.create_foreign_key(op.f(FK), 'model_versions', ['model_id', 'to_version'],
                                    ['model_id', 'version'])
    if sqlite:
        _sqlite_alias_triggers(create=True)
    op.drop_table('model_version_deletions')
    op.drop_table('context_tags')
    op.drop_table('model_version_tags')
