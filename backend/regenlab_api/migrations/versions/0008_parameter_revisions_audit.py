"""parameter sets become a patient's revisions; clinic policies; the audit trail

Revision ID: 0008
Revises: 0007
Create Date: 2027-01-15

`parameter_sets` gains its patient, device, parent revision, comment, status and approval, and
`name` becomes `label`; its revisions are numbered per patient (unique `patient_id, revision`
instead of `clinic_id, name, revision`).  No route wrote the table before: a row from before
keeps its values, with no patient and the status "draft".  `clinic_policies` holds each
clinic's policy, `audit_events` the record of actions, made append-only by triggers that refuse
any UPDATE or DELETE of its rows (on PostgreSQL and SQLite alike).

The downgrade drops the new tables and deletes the revisions (rows with a patient), which
layout 0007 has no place for; rows from before come back as they were.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None

_OLD_UNIQUE = ("clinic_id", "name", "revision")
_NEW_UNIQUE = "uq_parameter_sets_patient_id_revision"
# An unnamed constraint of 0001 gets this name when SQLite's batch mode copies the table.
_NAMING = {"uq": "uq_%(table_name)s_%(column_0_N_name)s"}

# The database itself refuses to change or delete an audit event, whatever the client.
_APPEND_ONLY = {
    "postgresql": [
        ("CREATE FUNCTION audit_events_append_only() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN "
         "RAISE EXCEPTION 'audit_events is append-only: % refused', TG_OP; END $$"),
        ("CREATE TRIGGER audit_events_append_only BEFORE UPDATE OR DELETE ON audit_events "
         "FOR EACH ROW EXECUTE FUNCTION audit_events_append_only()"),
    ],
    "sqlite": [
        ("CREATE TRIGGER audit_events_no_update BEFORE UPDATE ON audit_events "
         "BEGIN SELECT RAISE(ABORT, 'audit_events is append-only: UPDATE refused'); END"),
        ("CREATE TRIGGER audit_events_no_delete BEFORE DELETE ON audit_events "
         "BEGIN SELECT RAISE(ABORT, 'audit_events is append-only: DELETE refused'); END"),
    ],
}
_APPEND_ONLY_DROPPED = {
    "postgresql": ["DROP TRIGGER audit_events_append_only ON audit_events", "DROP FUNCTION audit_events_append_only()"],
    "sqlite": ["DROP TRIGGER audit_events_no_update", "DROP TRIGGER audit_events_no_delete"],
}


def _unique_named(columns: tuple[str, ...]) -> str:
    for constraint in sa.inspect(op.get_bind()).get_unique_constraints("parameter_sets"):
        if tuple(constraint["column_names"]) == columns:
            return constraint["name"] or _NAMING["uq"] % {"table_name": "parameter_sets",
                                                           "column_0_N_name": "_".join(columns)}
    raise LookupError(f"parameter_sets has no unique constraint on {columns}")


def upgrade() -> None:
    old_unique = _unique_named(_OLD_UNIQUE)
    with op.batch_alter_table("parameter_sets", naming_convention=_NAMING) as batch:
        batch.drop_constraint(old_unique, type_="unique")
        batch.alter_column("name", new_column_name="label", existing_type=sa.String(200), existing_nullable=False)
        batch.add_column(sa.Column("patient_id", sa.String(32), nullable=True))
        batch.add_column(sa.Column("device_id", sa.String(32), nullable=True))
        batch.add_column(sa.Column("parent_id", sa.String(32), nullable=True))
        batch.add_column(sa.Column("comment", sa.Text(), nullable=False, server_default=""))
        batch.add_column(sa.Column("imported_from", sa.String(64), nullable=True))
        batch.add_column(sa.Column("status", sa.String(16), nullable=False, server_default="draft"))
        batch.add_column(sa.Column("approved_by", sa.String(32), nullable=True))
        batch.add_column(sa.Column("approved_at", sa.DateTime(timezone=True), nullable=True))
        batch.add_column(sa.Column("approval_checks", sa.JSON(), nullable=True))
        batch.create_foreign_key("fk_parameter_sets_patient_id", "patients", ["patient_id"], ["id"], ondelete="CASCADE")
        batch.create_foreign_key("fk_parameter_sets_device_id", "devices", ["device_id"], ["id"], ondelete="SET NULL")
        batch.create_foreign_key("fk_parameter_sets_parent_id", "parameter_sets", ["parent_id"], ["id"],
                                 ondelete="SET NULL")
        batch.create_foreign_key("fk_parameter_sets_approved_by", "users", ["approved_by"], ["id"], ondelete="SET NULL")
        batch.create_unique_constraint(_NEW_UNIQUE, ["patient_id", "revision"])
        batch.create_index("ix_parameter_sets_patient_id", ["patient_id"], unique=False)

    op.create_table(
        "clinic_policies",
        sa.Column("clinic_id", sa.String(32), nullable=False),
        sa.Column("policy", sa.JSON(), nullable=False),
        sa.Column("updated_by", sa.String(32), nullable=True),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["clinic_id"], ["clinics.id"], ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["updated_by"], ["users.id"], ondelete="SET NULL"),
        sa.PrimaryKeyConstraint("clinic_id"),
    )
    op.create_table(
        "audit_events",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("clinic_id", sa.String(32), nullable=False),
        sa.Column("actor_id", sa.String(32), nullable=False),
        sa.Column("actor_email", sa.String(320), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("action", sa.String(64), nullable=False),
        sa.Column("object_type", sa.String(64), nullable=False),
        sa.Column("object_id", sa.String(64), nullable=False),
        sa.Column("before", sa.JSON(), nullable=True),
        sa.Column("after", sa.JSON(), nullable=True),
        sa.ForeignKeyConstraint(["clinic_id"], ["clinics.id"]),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("audit_events") as batch:
        batch.create_index("ix_audit_events_clinic_id", ["clinic_id"], unique=False)
    for statement in _APPEND_ONLY[op.get_bind().dialect.name]:
        op.execute(statement)


def downgrade() -> None:
    for statement in _APPEND_ONLY_DROPPED[op.get_bind().dialect.name]:
        op.execute(statement)
    op.drop_table("audit_events")
    op.drop_table("clinic_policies")
    connection = op.get_bind()
    connection.execute(sa.text("UPDATE parameter_sets SET parent_id = NULL"))
    connection.execute(sa.text("DELETE FROM parameter_sets WHERE patient_id IS NOT NULL"))
    with op.batch_alter_table("parameter_sets", naming_convention=_NAMING) as batch:
        batch.drop_index("ix_parameter_sets_patient_id")
        batch.drop_constraint(_NEW_UNIQUE, type_="unique")
        for name in ("approved_by", "parent_id", "device_id", "patient_id"):
            batch.drop_constraint(f"fk_parameter_sets_{name}", type_="foreignkey")
        for name in ("approval_checks", "approved_at", "approved_by", "status", "imported_from", "comment",
                     "parent_id", "device_id", "patient_id"):
            batch.drop_column(name)
        batch.alter_column("label", new_column_name="name", existing_type=sa.String(200), existing_nullable=False)
    with op.batch_alter_table("parameter_sets") as batch:  # a second pass: SQLite's copy names the renamed column
        batch.create_unique_constraint("uq_parameter_sets_clinic_id_name_revision", list(_OLD_UNIQUE))
