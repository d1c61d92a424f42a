"""jobs of a patient: a suggestion's job names the patient it suggests parameters for

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-17

A `suggest` job works on a patient, not on one trial (it may use several, or none: the reference
gait), so the job row names its patient, and `GET /api/patients/{id}/suggestions` lists a
patient's by that column.  Other kinds leave it null.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("patient_id", sa.String(32), nullable=True))
        batch.create_foreign_key("fk_jobs_patient_id_patients", "patients", ["patient_id"], ["id"], ondelete="CASCADE")
        batch.create_index("ix_jobs_patient_id", ["patient_id"])


def downgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.drop_index("ix_jobs_patient_id")
        batch.drop_constraint("fk_jobs_patient_id_patients", type_="foreignkey")
        batch.drop_column("patient_id")
