"""device provenance: a device adopted from an identification says where its profile came from

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-17

`identification_id` is the identification (the `identify` job) a device was adopted from, unique
so that one identification makes one device; `provenance` records it in words that outlive the
job and its trial (the trial's file name, the device identified against, who adopted it, when).
Devices made by hand have neither.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("devices") as batch:
        batch.add_column(sa.Column("identification_id", sa.String(32), nullable=True))
        batch.add_column(sa.Column("provenance", sa.JSON(), nullable=True))
        batch.create_unique_constraint("uq_devices_identification_id", ["identification_id"])


def downgrade() -> None:
    with op.batch_alter_table("devices") as batch:
        batch.drop_constraint("uq_devices_identification_id", type_="unique")
        batch.drop_column("provenance")
        batch.drop_column("identification_id")
