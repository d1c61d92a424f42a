"""names users see (trial file names, device and clinic names) without invisible or
direction-changing characters

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from regenlab_api.display_text import clean_display_text

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

_COLUMNS = (("trials", "filename", "upload"), ("devices", "name", "device"), ("clinics", "name", "clinic"))


def upgrade() -> None:
    connection = op.get_bind()
    for table_name, column, fallback in _COLUMNS:
        table = sa.table(table_name, sa.column("id", sa.String), sa.column(column, sa.String))
        for row_id, value in connection.execute(sa.select(table.c.id, table.c[column])).all():
            cleaned = clean_display_text(value) or fallback
            if cleaned != value:
                connection.execute(table.update().where(table.c.id == row_id).values({column: cleaned}))


def downgrade() -> None:
    """The removed characters are not kept: nothing to restore."""
