"""jobs keep their result and process id

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13 03:40:00
"""
import sqlalchemy as sa
from alembic import op

revision = '0002'
down_revision = '0001'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('trainingjob', schema=None) as batch_op:
        batch_op.add_column(sa.Column('result', sa.JSON(), nullable=True))
        batch_op.add_column(sa.Column('pid', sa.Integer(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('trainingjob', schema=None) as batch_op:
        batch_op.drop_column('pid')
        batch_op.drop_column('result')
