"""the iterations of smil dagger: who drove and how often the expert took over

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15 02:40:00
"""
import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = '0004'
down_revision = '0003'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        'daggeriteration',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('iteration', sa.Integer(), nullable=False),
        sa.Column('checkpoint_id', sqlmodel.sql.sqltypes.AutoString(), nullable=True),
        sa.Column('trained_checkpoint_id', sqlmodel.sql.sqltypes.AutoString(), nullable=True),
        sa.Column('episodes', sa.Integer(), nullable=False),
        sa.Column('frames', sa.Integer(), nullable=False),
        sa.Column('interventions', sa.Integer(), nullable=False),
        sa.Column('minutes', sa.Float(), nullable=False),
        sa.Column('interventions_per_minute', sa.Float(), nullable=True),
        sa.Column('autonomy', sa.Float(), nullable=True),
        sa.Column('success_rate', sa.Float(), nullable=True),
        sa.Column('created_at', sa.DateTime(), nullable=False),
        sa.PrimaryKeyConstraint('id'))
    with op.batch_alter_table('daggeriteration', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_daggeriteration_iteration'), ['iteration'], unique=True)


def downgrade() -> None:
    with op.batch_alter_table('daggeriteration', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_daggeriteration_iteration'))
    op.drop_table('daggeriteration')
