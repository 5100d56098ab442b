"""uploads keep their parse options and may be one axis of a shared file; audit log; refusals

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-17 20:45:00
"""

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # The form fields that decide how the file is parsed (axis_map, units, columns, ...):
    # a correction re-parses the stored content with them.
    op.add_column(
        "uploads", sa.Column("options", sa.JSON(), nullable=False, server_default=sa.text("'{}'"))
    )
    # One file holding several machine axes gives one upload per axis; the later ones name
    # the upload that holds the file and its signals (deleted with it).
    # Deleted with it by the service (no foreign key: SQLite cannot add one to a table).
    op.add_column("uploads", sa.Column("source_upload_id", sa.Integer(), nullable=True))
    op.create_index("ix_uploads_source_upload_id", "uploads", ["source_upload_id"])
    op.create_table(
        "audit_log",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("actor", sa.String(length=128), nullable=False),
        sa.Column("action", sa.String(length=32), nullable=False),
        sa.Column("subject", sa.String(length=128), nullable=False),
        sa.Column("detail", sa.JSON(), nullable=False),
    )
    op.create_index("ix_audit_log_at", "audit_log", ["at"])
    op.create_table(
        "upload_refusals",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("actor", sa.String(length=128), nullable=False),
        sa.Column("machine", sa.String(length=64), nullable=False),
        sa.Column("axis", sa.String(length=16), nullable=True),
        sa.Column("filename", sa.String(length=255), nullable=False),
        sa.Column("status_code", sa.Integer(), nullable=False),
        sa.Column("message", sa.Text(), nullable=False),
        sa.Column("field", sa.String(length=64), nullable=True),
    )
    op.create_index("ix_upload_refusals_machine_at", "upload_refusals", ["machine", "at"])


def downgrade() -> None:
    op.drop_index("ix_upload_refusals_machine_at", "upload_refusals")
    op.drop_table("upload_refusals")
    op.drop_index("ix_audit_log_at", "audit_log")
    op.drop_table("audit_log")
    op.drop_index("ix_uploads_source_upload_id", "uploads")
    with op.batch_alter_table("uploads") as batch:
        batch.drop_column("source_upload_id")
        batch.drop_column("options")
