"""The clinic's accounts, for its admins: list, create, change role, deactivate, reset password."""

from __future__ import annotations

from fastapi import APIRouter

from ... import crud, security
from ...identity import normalize_email
from ...models import Role, User
from ...problems import Problem
from ...schemas import UserIn, UserOut, UserPatch
from ..deps import CanManageUsers, ServicesDep, SessionDep, get_owned

router = APIRouter(prefix="/users", tags=["users"])


@router.get("", response_model=list[UserOut])
def list_users(user: CanManageUsers, session: SessionDep) -> list[User]:
    return crud.list_users(session, clinic_id=user.clinic_id)


@router.post("", response_model=UserOut, status_code=201)
def create_user(body: UserIn, user: CanManageUsers, session: SessionDep) -> User:
    """A new account in the caller's clinic; emails are unique across RegenLab."""
    if crud.find_user(session, email=body.email) is not None:
        raise Problem(409, "Conflict", f"email: an account with email {normalize_email(body.email)!r} exists",
                      code="duplicate_email", field="email")
    clinic = crud.clinic_of(session, user.clinic_id)
    created = crud.create_user(session, clinic=clinic, email=body.email, password=body.password, role=body.role)
    session.commit()
    return created


@router.patch("/{user_id}", response_model=UserOut)
def update_user(user_id: str, body: UserPatch, user: CanManageUsers, session: SessionDep,
                services: ServicesDep) -> User:
    """Change an account's role, deactivate or reactivate it, or set a new password.  An admin
    cannot demote or deactivate themselves (the clinic would be left without its admin); a
    deactivated account's tokens stop working within the token cache's TTL."""
    target = get_owned(session, User, user_id, user)
    if target.id == user.id and (body.is_active is False or (body.role is not None and body.role != Role.admin.value)):
        raise Problem(409, "Conflict", "an admin cannot demote or deactivate their own account; ask another admin",
                      code="own_account")
    if body.role is not None:
        target.role = Role(body.role)
    if body.is_active is not None:
        target.is_active = body.is_active
    if body.password is not None:
        target.password_hash = security.hash_password(body.password)
    if body.is_active is False or body.password is not None:
        crud.revoke_user_tokens(session, user_id=target.id)
    session.commit()
    services.token_cache.evict_user(target.id)
    return target
