"""Accounts: bearer tokens (OAuth2 password flow), browser cookie sessions, who am I."""

from __future__ import annotations

import math
from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response
from fastapi.security import OAuth2PasswordRequestForm
from sqlalchemy.orm import Session

from ... import crud, security
from ...auth_cache import AuthenticatedUser
from ...login_throttle import LoginThrottled
from ...models import Clinic, User
from ...permissions import ROLE_PERMISSIONS
from ...problems import Problem
from ...schemas import LoginIn, MeOut, TokenOut
from ...services import Services
from ..deps import SESSION_COOKIE, PublicRoute, ServicesDep, SessionDep, SignedIn, request_token

router = APIRouter(prefix="/auth", tags=["auth"])


def _bad_credentials() -> Problem:
    # `error` is the OAuth2 name (RFC 6749 5.2) for clients that look for it.
    return Problem(401, "Invalid credentials", "the email or password is wrong", code="invalid_credentials",
                   error="invalid_grant")


def _checked_login(services: Services, session: Session, email: str, password: str) -> User:
    """The account for these credentials; 401 when wrong, 429 while the account's recent failures
    are at the limit (`login_throttle`), without checking the password then."""
    throttle = services.login_throttle
    try:
        key = throttle.reserve(email)
    except LoginThrottled as refused:
        seconds = max(math.ceil(refused.retry_after_s), 1)
        raise Problem(429, "Too many failed logins",
                      f"too many failed logins for {refused.account}; try again in {seconds} s",
                      code="too_many_failed_logins", headers={"Retry-After": str(seconds)}) from None
    user = crud.authenticate(session, email=email, password=password)
    if user is None:
        raise _bad_credentials()
    throttle.succeeded(key)
    return user


def _me(session: SessionDep, user: AuthenticatedUser) -> MeOut:
    clinic = session.get(Clinic, user.clinic_id)
    assert clinic is not None
    return MeOut(id=user.id, email=user.email, role=user.role.value,
                 permissions=sorted(permission.value for permission in ROLE_PERMISSIONS[user.role]),
                 clinic={"id": clinic.id, "name": clinic.name})


@router.post("/token", response_model=TokenOut, dependencies=[PublicRoute])
def token(form: Annotated[OAuth2PasswordRequestForm, Depends()], session: SessionDep,
          services: ServicesDep) -> TokenOut:
    """OAuth2 password flow: form fields `username` (the email) and `password`."""
    user = _checked_login(services, session, form.username, form.password)
    ttl_s = services.settings.regenlab_token_ttl_s
    issued = crud.issue_token(session, user=user, ttl_s=ttl_s)
    session.commit()
    return TokenOut(access_token=issued, expires_in=ttl_s)


@router.post("/login", response_model=MeOut, dependencies=[PublicRoute])
def login(body: LoginIn, response: Response, session: SessionDep, services: ServicesDep) -> MeOut:
    """Browser login: sets the HttpOnly session cookie and returns the user."""
    user = _checked_login(services, session, body.email, body.password)
    settings = services.settings
    issued = crud.issue_token(session, user=user, ttl_s=settings.regenlab_token_ttl_s)
    me = _me(session, user)
    session.commit()
    response.set_cookie(SESSION_COOKIE, issued, max_age=settings.regenlab_token_ttl_s, httponly=True,
                        secure=settings.regenlab_env == "production", samesite="lax", path="/")
    return me


@router.post("/logout", status_code=204)
def logout(request: Request, _user: SignedIn, session: SessionDep, services: ServicesDep) -> Response:
    """Ends this token or session (other sessions of the user stay valid).  This process refuses
    it at once; other API processes within the token cache's TTL."""
    found = request_token(request)
    if found is not None:
        crud.revoke_token(session, token=found[0])
        session.commit()
        services.token_cache.evict(security.token_digest(found[0]))
    response = Response(status_code=204)
    response.delete_cookie(SESSION_COOKIE, path="/")
    return response


@router.get("/me", response_model=MeOut)
def me(user: SignedIn, session: SessionDep) -> MeOut:
    return _me(session, user)
