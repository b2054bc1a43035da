"""local jobs say which server runs them: servers sharing one catalog (PostgreSQL) each
interrupt only their own leftovers when they start

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-17 13:30:00
"""
import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = '0006'
down_revision = '0005'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('trainingjob', schema=None) as batch_op:
        batch_op.add_column(sa.Column('server', sqlmodel.sql.sqltypes.AutoString(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('trainingjob', schema=None) as batch_op:
        batch_op.drop_column('server')
