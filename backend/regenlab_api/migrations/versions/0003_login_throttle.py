"""failed logins counted in the database; stored emails in their one canonical spelling

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from regenlab_api.identity import normalize_email

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "login_throttle",
        sa.Column("account_key", sa.String(320), primary_key=True),
        sa.Column("failed_at_s", sa.JSON(), nullable=False),
        sa.Column("last_failed_at_s", sa.Float(), nullable=False),
    )
    op.create_index("ix_login_throttle_last_failed_at_s", "login_throttle", ["last_failed_at_s"])
    _canonical_emails()


def _canonical_emails() -> None:
    """Emails were stored stripped and lower-cased; the canonical form also folds Unicode."""
    connection = op.get_bind()
    users = sa.table("users", sa.column("id", sa.String), sa.column("email", sa.String))
    rows = connection.execute(sa.select(users.c.id, users.c.email)).all()
    canonical = {user_id: normalize_email(email) for user_id, email in rows}
    spellings: dict[str, list[str]] = {}
    for user_id, email in canonical.items():
        spellings.setdefault(email, []).append(user_id)
    clashes = {email: ids for email, ids in spellings.items() if len(ids) > 1}
    if clashes:
        raise RuntimeError(f"accounts whose emails are one address in canonical form: {clashes}; "
                           "merge or rename them, then migrate again")
    for user_id, email in rows:
        if canonical[user_id] != email:
            connection.execute(users.update().where(users.c.id == user_id).values(email=canonical[user_id]))


def downgrade() -> None:
    op.drop_index("ix_login_throttle_last_failed_at_s", table_name="login_throttle")
    op.drop_table("login_throttle")
