"""stored JSON spells N·m·s/rad `_nms_rad` (was `_nms_per_rad`); device profiles move to layout version 2

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-18

The fields whose unit was spelled `_nms_per_rad` are renamed wherever the database keeps them
as JSON keys, at any depth: device profiles (`devices.profile`, whose `schema_version` steps
from 1 to 2 as `regenlab_schema.device` reads it), parameter sets (`parameter_sets.params`,
controller parameters) and jobs (`jobs.params`, `jobs.result`, which hold a kind's parameter
and result models).  Stride records and trial summaries hold none of these fields; error
messages (`trials.error`, `jobs.error`) are text about what happened then and stay as written.

The names are listed here, not imported, so that this step does what it did whatever the code
says later.  Every new name is one no field had before this revision, so the downgrade, which
renames them back and returns profiles to version 1, restores the rows exactly.
"""

from __future__ import annotations

from typing import Any

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None

_RENAMED = (
    "viscous_friction_nms_per_rad",  # DriveParams (Table 5.2 b)
    "flexion_gamma0_nms_per_rad",  # ControllerParams (Table 5.3)
    "flexion_gamma1_nms_per_rad_per_m_s",
    "extension_delta_m_nms_per_rad_per_m_s",
    "baseline_extension_terminal_damping_nms_per_rad",
    "damping_nms_per_rad",  # passive-drive requests and results
    "damping_after_nms_per_rad",
    "target_damping_nms_per_rad",
    "reference_damping_nms_per_rad",
    "boundary_damping_nms_per_rad",
    "short_circuit_damping_nms_per_rad",
    "output_short_circuit_damping_nms_per_rad",
    "b_max_nms_per_rad",
    "b_crit_nms_per_rad",
    "max_abs_damping_error_nms_per_rad",
    "rms_damping_error_nms_per_rad",
    "motor_damping_nms_per_rad",
    "commanded_motor_damping_nms_per_rad",
    "damping_grid_nms_per_rad",
    "dampings_nms_per_rad",
)
_UPGRADE = {old: old.replace("_nms_per_rad", "_nms_rad") for old in _RENAMED}
_DOWNGRADE = {new: old for old, new in _UPGRADE.items()}
_PROFILE_VERSIONS = {"upgrade": (1, 2), "downgrade": (2, 1)}

_JSON_COLUMNS = (("parameter_sets", "params"), ("jobs", "params"), ("jobs", "result"))


def _respelled(value: Any, names: dict[str, str]) -> Any:
    """`value` with every object key in `names` renamed, at any depth, key order kept."""
    if isinstance(value, dict):
        return {names.get(key, key): _respelled(item, names) for key, item in value.items()}
    if isinstance(value, list):
        return [_respelled(item, names) for item in value]
    return value


def _profile(profile: Any, names: dict[str, str], versions: tuple[int, int]) -> Any:
    out = _respelled(profile, names)
    if isinstance(out, dict) and out.get("schema_version") == versions[0]:
        out["schema_version"] = versions[1]
    return out


def _rewrite(direction: str) -> None:
    names = _UPGRADE if direction == "upgrade" else _DOWNGRADE
    spelling = "%nms_per_rad%" if direction == "upgrade" else "%nms_rad%"
    connection = op.get_bind()
    devices = sa.table("devices", sa.column("id", sa.String), sa.column("profile", sa.JSON))
    for row_id, profile in connection.execute(sa.select(devices.c.id, devices.c.profile)).all():
        rewritten = _profile(profile, names, _PROFILE_VERSIONS[direction])
        if rewritten != profile:
            connection.execute(devices.update().where(devices.c.id == row_id).values(profile=rewritten))
    for table_name, column in _JSON_COLUMNS:
        table = sa.table(table_name, sa.column("id", sa.String), sa.column(column, sa.JSON))
        holding = sa.cast(table.c[column], sa.Text).like(spelling)
        for row_id, value in connection.execute(sa.select(table.c.id, table.c[column]).where(holding)).all():
            rewritten = _respelled(value, names)
            if rewritten != value:
                connection.execute(table.update().where(table.c.id == row_id).values({column: rewritten}))


def upgrade() -> None:
    _rewrite("upgrade")


def downgrade() -> None:
    _rewrite("downgrade")
