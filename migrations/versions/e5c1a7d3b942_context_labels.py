"""context labels: contexts, jobs and support trials keyed by labels; versions carry a schema

Revision ID: e5c1a7d3b942
Revises: b7d2e4f1a903
Create Date: 2027-01-08 10:00:00

Every (surface, tool) row becomes labels {"surface": s, "tool": t} with the key
"surface=s,tool=t"; every version gets the swab's signal schema and an empty base context.
The downgrade reverses it for swab rows and refuses a database holding anything else.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

revision: str = 'e5c1a7d3b942'
down_revision: str | None = 'b7d2e4f1a903'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

KEYED = ('contexts', 'adaptation_jobs', 'support_trials')
SWAB_LABELS = ['surface', 'tool']


def _channels() -> list[dict[str, str]]:
    groups = [('position', 'q', 'rad'), ('velocity', 'dq', 'rad/s'), ('torque', 'tau', 'N·m')]
    out = [{'name': f'{p}{i}', 'unit': u, 'group': g} for g, p, u in groups for i in range(1, 7)]
    out += [{'name': n, 'unit': 'N' if n[0] == 'f' else 'N·m', 'group': 'ft'}
            for n in ('fx', 'fy', 'fz', 'mx', 'my', 'mz')]
    return out


# signals.swab.SWAB.to_dict() as it was when this revision was written: a migration keeps
# the values it wrote, whatever the package says later.
SWAB_SCHEMA: dict[str, Any] = {
    'format': 'tipforce.signals/1', 'name': 'ur5e-swab', 'channels': _channels(),
    'label': {'name': 'fsr', 'unit': 'ADC counts', 'description': 'FSR inside the sponge'},
    'sample_rate_hz': 300.0, 'context_labels': SWAB_LABELS,
    'description': "UR5e joint positions, velocities, commanded torques and wrist F/T → the "
                   "FSR inside the swab's sponge (the paper's case)",
    'extra': {'label_per_newton': 120.0},
}


def _pk(name: str) -> str:
    return 'digest' if name == 'support_trials' else 'id'


def _table(name: str, *columns: str) -> sa.TableClause:
    """Return a lightweight table of the primary key and these columns (JSON ones typed)."""
    types = {'labels': sa.JSON(), 'signal_schema': sa.JSON(), 'base_context': sa.JSON(),
             'context_key': sa.String(512)}
    return sa.table(name, sa.column(_pk(name)),
                    *(sa.column(c, types.get(c, sa.String(64))) for c in columns))


def _labels_from_surface_tool(name: str) -> None:
    table = _table(name, 'surface', 'tool', 'labels', 'context_key')
    pk = table.c[_pk(name)]
    rows = op.get_bind().execute(sa.select(pk, table.c.surface, table.c.tool)).all()
    if not rows:
        return
    op.get_bind().execute(
        table.update().where(pk == sa.bindparam('_pk'))
        .values(labels=sa.bindparam('_labels', type_=sa.JSON()),
                context_key=sa.bindparam('_key')),
        [{'_pk': k, '_labels': {'surface': s, 'tool': t}, '_key': f'surface={s},tool={t}'}
         for k, s, t in rows])


def _surface_tool_from_labels(name: str) -> None:
    table = _table(name, 'surface', 'tool', 'labels')
    pk = table.c[_pk(name)]
    rows = op.get_bind().execute(sa.select(pk, table.c.labels)).all()
    if not rows:
        return
    op.get_bind().execute(
        table.update().where(pk == sa.bindparam('_pk'))
        .values(surface=sa.bindparam('_surface'), tool=sa.bindparam('_tool')),
        [{'_pk': k, '_surface': labels['surface'], '_tool': labels['tool']}
         for k, labels in rows])


def _labels(value: Any) -> Any:
    # A JSON column read back as text (a driver that does not decode it) is parsed here.
    return json.loads(value) if isinstance(value, str) else value


def _refuse_non_swab() -> None:
    bind = op.get_bind()
    problems = []
    for name in KEYED:
        table = _table(name, 'labels', 'context_key')
        bad = [key for _, labels, key in bind.execute(
            sa.select(table.c[_pk(name)], table.c.labels, table.c.context_key))
            if list(_labels(labels)) != SWAB_LABELS]
        if bad:
            problems.append(f"{len(bad)} row(s) of {name} (e.g. {bad[0]!r})")
    versions = _table('model_versions', 'signal_schema')
    bad_versions = [i for i, doc in bind.execute(
        sa.select(versions.c.id, versions.c.signal_schema))
        if _labels(doc).get('context_labels') != SWAB_LABELS
        or [c['name'] for c in _labels(doc)['channels']]
        != [c['name'] for c in SWAB_SCHEMA['channels']]]
    if bad_versions:
        problems.append(f"{len(bad_versions)} model version(s) with another signal schema "
                        f"(ids {bad_versions[:5]})")
    if problems:
        raise RuntimeError(
            "cannot downgrade below context labels: the previous schema holds only swab "
            f"contexts (surface, tool), but the database has {'; '.join(problems)}; delete "
            "or export those first")


def upgrade() -> None:
    # Nullable first, filled, then NOT NULL: batch mode rebuilds each SQLite table once.
    with op.batch_alter_table('model_versions', schema=None) as batch_op:
        batch_op.add_column(sa.Column('signal_schema', sa.JSON(), nullable=True))
        batch_op.add_column(sa.Column('base_context', sa.JSON(), nullable=True))
    versions = _table('model_versions', 'signal_schema', 'base_context')
    op.get_bind().execute(versions.update().values(signal_schema=SWAB_SCHEMA, base_context={}))
    with op.batch_alter_table('model_versions', schema=None) as batch_op:
        batch_op.alter_column('signal_schema', existing_type=sa.JSON(), nullable=False)
        batch_op.alter_column('base_context', existing_type=sa.JSON(), nullable=False)

    for name in KEYED:
        with op.batch_alter_table(name, schema=None) as batch_op:
            batch_op.add_column(sa.Column('labels', sa.JSON(), nullable=True))
            batch_op.add_column(sa.Column('context_key', sa.String(length=512), nullable=True))
        _labels_from_surface_tool(name)
        with op.batch_alter_table(name, schema=None) as batch_op:
            if name == 'contexts':
                batch_op.drop_constraint(op.f('uq_contexts_model_version_id_surface_tool'),
                                         type_='unique')
            if name == 'support_trials':
                batch_op.drop_index('ix_support_trials_surface_tool')
            batch_op.alter_column('labels', existing_type=sa.JSON(), nullable=False)
            batch_op.alter_column('context_key', existing_type=sa.String(length=512),
                                  nullable=False)
            batch_op.drop_column('surface')
            batch_op.drop_column('tool')
            if name == 'contexts':
                batch_op.create_unique_constraint(
                    op.f('uq_contexts_model_version_id_context_key'),
                    ['model_version_id', 'context_key'])
            if name == 'support_trials':
                batch_op.create_index('ix_support_trials_context_key', ['context_key'],
                                      unique=False)


def downgrade() -> None:
    _refuse_non_swab()
    for name in KEYED:
        with op.batch_alter_table(name, schema=None) as batch_op:
            batch_op.add_column(sa.Column('surface', sa.String(length=64), nullable=True))
            batch_op.add_column(sa.Column('tool', sa.String(length=64), nullable=True))
        _surface_tool_from_labels(name)
        with op.batch_alter_table(name, schema=None) as batch_op:
            if name == 'contexts':
                batch_op.drop_constraint(op.f('uq_contexts_model_version_id_context_key'),
                                         type_='unique')
            if name == 'support_trials':
                batch_op.drop_index('ix_support_trials_context_key')
            batch_op.alter_column('surface', existing_type=sa.String(length=64),
                                  nullable=False)
            batch_op.alter_column('tool', existing_type=sa.String(length=64), nullable=False)
            batch_op.drop_column('labels')
            batch_op.drop_column('context_key')
            if name == 'contexts':
                batch_op.create_unique_constraint(
                    op.f('uq_contexts_model_version_id_surface_tool'),
                    ['model_version_id', 'surface', 'tool'])
            if name == 'support_trials':
                batch_op.create_index('ix_support_trials_surface_tool', ['surface', 'tool'],
                                      unique=False)
    with op.batch_alter_table('model_versions', schema=None) as batch_op:
        batch_op.drop_column('base_context')
        batch_op.drop_column('signal_schema')
