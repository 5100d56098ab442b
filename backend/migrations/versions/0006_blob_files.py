"""content and AE samples in files beside a SQLite database (backend/storage/blobs.py)

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-14 05:00:00
"""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # NULL: the content is in upload_chunks (PostgreSQL, and uploads stored before 0006)
    op.add_column("uploads", sa.Column("content_key", sa.String(length=100), nullable=True))
    # NULL: the samples are in ae_records.samples (then empty when these are set)
    op.add_column("ae_records", sa.Column("samples_key", sa.String(length=64), nullable=True))
    op.add_column("ae_records", sa.Column("samples_offset", sa.BigInteger(), nullable=True))


def downgrade() -> None:
    op.drop_column("ae_records", "samples_offset")
    op.drop_column("ae_records", "samples_key")
    op.drop_column("uploads", "content_key")
