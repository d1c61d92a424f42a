"""Who may do what: the role matrix, in one place.

Every route under `/api` declares exactly one rule (`RouteRule`): public, any signed-in user,
or one `Permission`.  The rule is enforced by the route's dependency and published in the
OpenAPI document as `x-regenlab-permission`, where the role-inventory test reads it, so a
route without a rule fails CI.

- researcher: reads the clinic's data, uploads trials, runs analyses, predictions and comparisons;
- clinician: also manages patients, devices and jobs, saves parameter revisions and approves them;
- admin: also manages the clinic's users and its policy.
"""

from __future__ import annotations

import enum

from .models import Role


class Permission(str, enum.Enum):
    read = "read"  #: see the clinic's patients, devices, trials, jobs and results
    upload = "upload"  #: upload trial logs (their analysis is queued)
    compute = "compute"  #: analyse, predict, compare, the drive designer
    manage_patients = "manage_patients"  #: create, change and delete patients
    manage_devices = "manage_devices"  #: create, change and delete devices
    manage_jobs = "manage_jobs"  #: cancel jobs
    save_revisions = "save_revisions"  #: save controller parameter revisions
    approve = "approve"  #: approve parameter revisions for export to a device
    manage_users = "manage_users"  #: the clinic's accounts and their roles
    manage_policy = "manage_policy"  #: the clinic's policy (limits, approval rules)


_RESEARCHER = frozenset({Permission.read, Permission.upload, Permission.compute})
_CLINICIAN = _RESEARCHER | {Permission.manage_patients, Permission.manage_devices, Permission.manage_jobs,
                            Permission.save_revisions, Permission.approve}
_ADMIN = _CLINICIAN | {Permission.manage_users, Permission.manage_policy}

ROLE_PERMISSIONS: dict[Role, frozenset[Permission]] = {
    Role.researcher: _RESEARCHER,
    Role.clinician: _CLINICIAN,
    Role.admin: _ADMIN,
}

PUBLIC = "public"  #: no credentials needed (health, login)
SIGNED_IN = "signed_in"  #: any active account, acting on itself only (me, logout)
RouteRule = str  #: PUBLIC, SIGNED_IN or a Permission's value

OPENAPI_KEY = "x-regenlab-permission"

_ACTIONS = {
    Permission.read: "read this clinic's data",
    Permission.upload: "upload trial logs",
    Permission.compute: "run computations",
    Permission.manage_patients: "create, change or delete patients",
    Permission.manage_devices: "create, change or delete devices",
    Permission.manage_jobs: "cancel jobs",
    Permission.save_revisions: "save parameter revisions",
    Permission.approve: "approve parameter revisions",
    Permission.manage_users: "manage user accounts",
    Permission.manage_policy: "change the clinic's policy",
}


def allows(role: Role, permission: Permission) -> bool:
    return permission in ROLE_PERMISSIONS[role]


def roles_with(permission: Permission) -> list[Role]:
    return [role for role in Role if allows(role, permission)]


def refusal(role: Role, permission: Permission) -> str:
    """Why a role is refused, and who may do it instead."""
    allowed = " or ".join(f"{role.value}s" for role in roles_with(permission))
    return f"a {role.value} may not {_ACTIONS[permission]}; this needs the {permission.value} permission ({allowed})"
