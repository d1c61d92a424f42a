"""The audit trail: one append-only `AuditEvent` per create, import, approval, export and
policy change, written in the same transaction as the action (`record` adds it to the caller's
session; the route's commit stores both or neither).  The database's triggers (migration 0008)
refuse any UPDATE or DELETE of an event, and the ORM refuses them before they reach it, with
this module's error."""

from __future__ import annotations

from typing import Any

from sqlalchemy import event, func, select
from sqlalchemy.orm import Session

from .auth_cache import AuthenticatedUser
from .models import AuditEvent


class AuditTrailIsAppendOnly(RuntimeError):
    """An audit event was about to be changed or deleted."""


@event.listens_for(AuditEvent, "before_update")
@event.listens_for(AuditEvent, "before_delete")
def _refuse_rewrites(_mapper: Any, _connection: Any, target: AuditEvent) -> None:
    raise AuditTrailIsAppendOnly(f"audit event {target.id} cannot be changed or deleted: the trail is append-only")


def record(session: Session, *, user: AuthenticatedUser, action: str, object_type: str, object_id: str,
           before: dict[str, Any] | None, after: dict[str, Any] | None) -> AuditEvent:
    """Add one event to the caller's transaction (`before`/`after`: JSON of the object)."""
    audit_event = AuditEvent(clinic_id=user.clinic_id, actor_id=user.id, actor_email=user.email, action=action,
                             object_type=object_type, object_id=object_id, before=before, after=after)
    session.add(audit_event)
    return audit_event


def page(session: Session, *, clinic_id: str, limit: int, offset: int) -> tuple[list[AuditEvent], int]:
    """The clinic's events newest first (by id: ids grow with each insert), and their count."""
    scoped = select(AuditEvent).where(AuditEvent.clinic_id == clinic_id)
    total = session.scalar(select(func.count()).select_from(scoped.subquery())) or 0
    events = list(session.scalars(scoped.order_by(AuditEvent.id.desc()).limit(limit).offset(offset)))
    return events, total
