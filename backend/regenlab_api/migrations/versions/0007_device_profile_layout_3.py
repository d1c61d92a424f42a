"""device profiles move to layout version 3, keeping the old defaults of the fields whose default changed

Revision ID: 0007
Revises: 0006
Create Date: 2027-01-08

Layout 3 reads Table 5.2's friction on the lead screw by default (`drive.friction_frame`
"lead_screw", was "knee") and has a leg of I = 0.30 kg·m², l = 0.30 m by default (were 0.25 and
0.25).  A stored profile of layout 2, or one without a version that does not name its friction
frame (as `DeviceProfile.read_stored` reads it), gets each of these fields it omits written with
its old default, and `schema_version` 3: every row keeps its meaning.  Other rows are left as
they are.  Profiles held inside job parameters carry their version and are upgraded when read.

The defaults are written here, not imported, so that this step does what it did whatever the code
says later.  The downgrade writes, where a layout-3 profile omits them, the layout-3 defaults and
returns it to version 2, so that it keeps its meaning in layout 2; a row RegenLab wrote (every
field present) comes back exactly as it was.
"""

from __future__ import annotations

from typing import Any

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None

_DEFAULTS = {  # field path → (default of layout 2, default of layout 3)
    ("drive", "friction_frame"): ("knee", "lead_screw"),
    ("leg", "inertia_about_knee_kg_m2"): (0.25, 0.30),
    ("leg", "com_distance_m"): (0.25, 0.30),
}


def _filled(profile: dict[str, Any], layout: int) -> dict[str, Any]:
    """`profile` with each field of `_DEFAULTS` it omits set to the default of `layout` (2 or 3)."""
    out = dict(profile)
    for (section, name), defaults in _DEFAULTS.items():
        part = out.get(section, {})
        if isinstance(part, dict) and name not in part:
            out[section] = {**part, name: defaults[layout - 2]}
    return out


def _is_unversioned_old(profile: dict[str, Any]) -> bool:
    drive = profile.get("drive")
    return "schema_version" not in profile and not (isinstance(drive, dict) and "friction_frame" in drive)


def _upgraded(profile: Any) -> Any:
    if isinstance(profile, dict) and (profile.get("schema_version") == 2 or _is_unversioned_old(profile)):
        return {**_filled(profile, 2), "schema_version": 3}
    return profile


def _downgraded(profile: Any) -> Any:
    if isinstance(profile, dict) and profile.get("schema_version") == 3:
        return {**_filled(profile, 3), "schema_version": 2}
    return profile


def _rewrite(rewritten_of: Any) -> None:
    connection = op.get_bind()
    devices = sa.table("devices", sa.column("id", sa.String), sa.column("profile", sa.JSON))
    for row_id, profile in connection.execute(sa.select(devices.c.id, devices.c.profile)).all():
        rewritten = rewritten_of(profile)
        if rewritten != profile:
            connection.execute(devices.update().where(devices.c.id == row_id).values(profile=rewritten))


def upgrade() -> None:
    _rewrite(_upgraded)


def downgrade() -> None:
    _rewrite(_downgraded)
