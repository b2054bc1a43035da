"""episodes count the person's interventions and the policy's share of autonomous frames

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-15 02:20:00
"""
import sqlalchemy as sa
from alembic import op

revision = '0003'
down_revision = '0002'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('episode', schema=None) as batch_op:
        batch_op.add_column(sa.Column('interventions', sa.Integer(), nullable=False,
                                      server_default='0'))
        batch_op.add_column(sa.Column('intervention_spans', sa.JSON(), nullable=False,
                                      server_default='[]'))
        batch_op.add_column(sa.Column('policy_spans', sa.JSON(), nullable=False,
                                      server_default='[]'))
        batch_op.add_column(sa.Column('autonomy', sa.Float(), nullable=True))
        batch_op.create_index(batch_op.f('ix_episode_interventions'), ['interventions'], unique=False)


def downgrade() -> None:
    with op.batch_alter_table('episode', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_episode_interventions'))
        batch_op.drop_column('autonomy')
        batch_op.drop_column('policy_spans')
        batch_op.drop_column('intervention_spans')
        batch_op.drop_column('interventions')
