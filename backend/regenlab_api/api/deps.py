"""Route dependencies as named aliases, so route signatures read as plain types."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated, TypeVar

from fastapi import Depends, HTTPException, Request
from sqlalchemy import Connection
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from .. import crud, security
from ..auth_cache import AuthenticatedUser
from ..blobs import BlobStore
from ..models import Trial
from ..permissions import PUBLIC, SIGNED_IN, Permission, RouteRule, allows, refusal
from ..problems import Problem, not_found
from ..services import Services

T = TypeVar("T")


async def get_services(request: Request) -> Services:
    """The process's long-lived parts (async: no I/O, so no threadpool round trip)."""
    return request.app.state.services


ServicesDep = Annotated[Services, Depends(get_services)]


def get_session(services: ServicesDep) -> Iterator[Session]:
    """One session per request; committed by the route, rolled back on error."""
    session = services.session_factory()
    try:
        yield session
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


SessionDep = Annotated[Session, Depends(get_session)]


# --- authentication ---------------------------------------------------------------------

SESSION_COOKIE = "regenlab_session"
CSRF_HEADER = "X-Requested-With"
CSRF_VALUE = "regenlab"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


def request_token(request: Request) -> tuple[str, str] | None:
    """(token, "bearer" | "cookie") from the Authorization header, else the session cookie."""
    header = request.headers.get("authorization", "")
    scheme, _, credentials = header.partition(" ")
    if scheme.lower() == "bearer" and credentials.strip():
        return credentials.strip(), "bearer"
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie:
        return cookie, "cookie"
    return None


def _unauthenticated(detail: str) -> HTTPException:
    # HTTPException rather than Problem: a 401 must carry WWW-Authenticate (RFC 9110 11.6.1).
    return HTTPException(401, detail, headers={"WWW-Authenticate": "Bearer"})


def look_up_caller(services: Services, db: Session | Connection, digest: str) -> AuthenticatedUser | None:
    """The caller a token digest stands for, from the database, remembered in the token cache
    (see `auth_cache` for how long); None for an unknown, expired or revoked token."""
    cache = services.token_cache
    started_s = cache.now_s()
    found = crud.token_owner(db, digest=digest)
    if found is None:
        return None
    user, expires_at = found
    cache.put(digest, user, expires_at, looked_up_at_s=started_s)
    return user


def _look_up_caller_now(services: Services, digest: str) -> AuthenticatedUser | None:
    with services.engine.connect() as connection:
        return look_up_caller(services, connection, digest)


async def current_user(request: Request, services: ServicesDep) -> AuthenticatedUser:
    """The caller; 401 without valid credentials, 403 for a cookie-authenticated unsafe request
    without the CSRF header (a cross-site form cannot set it).

    A token the token cache vouches for costs no query and no thread; otherwise one query
    runs in the threadpool (never on the event loop)."""
    found = request_token(request)
    if found is None:
        raise _unauthenticated("log in first: send 'Authorization: Bearer <token>' or the session cookie")
    token, how = found
    digest = security.token_digest(token)
    user = services.token_cache.get(digest)
    if user is None:
        user = await run_in_threadpool(_look_up_caller_now, services, digest)
    if user is None:
        raise _unauthenticated("the token or session is invalid or has expired; log in again")
    if how == "cookie" and request.method not in SAFE_METHODS and request.headers.get(CSRF_HEADER) != CSRF_VALUE:
        raise Problem(403, "Forbidden", f"cookie-authenticated {request.method} requests must carry the header "
                      f"'{CSRF_HEADER}: {CSRF_VALUE}'", code="csrf_header_missing")
    return user


CurrentUser = Annotated[AuthenticatedUser, Depends(current_user)]


# --- access rules (see `permissions`) ---------------------------------------------------


class AccessRule:
    """A route's one access rule, as a dependency; `rule` is what OpenAPI publishes."""

    rule: RouteRule


class _Public(AccessRule):
    rule = PUBLIC

    async def __call__(self) -> None:
        return None


class _SignedIn(AccessRule):
    rule = SIGNED_IN

    async def __call__(self, user: CurrentUser) -> AuthenticatedUser:
        return user


class _Needs(AccessRule):
    def __init__(self, permission: Permission) -> None:
        self.permission, self.rule = permission, permission.value

    async def __call__(self, user: CurrentUser) -> AuthenticatedUser:
        if not allows(user.role, self.permission):
            raise Problem(403, "Forbidden", refusal(user.role, self.permission), code="permission_denied",
                          permission=self.permission.value, role=user.role.value)
        return user


_NEEDS = {permission: _Needs(permission) for permission in Permission}  # one instance each: FastAPI caches per call

PublicRoute = Depends(_Public())  #: `dependencies=[PublicRoute]` on a route open to everyone
SignedIn = Annotated[AuthenticatedUser, Depends(_SignedIn())]  #: any account, acting on itself
CanRead = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.read])]
CanUpload = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.upload])]
CanCompute = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.compute])]
CanManagePatients = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.manage_patients])]
CanManageDevices = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.manage_devices])]
CanManageJobs = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.manage_jobs])]
CanManageUsers = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.manage_users])]
CanSaveRevisions = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.save_revisions])]
CanApprove = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.approve])]
CanManagePolicy = Annotated[AuthenticatedUser, Depends(_NEEDS[Permission.manage_policy])]

_KIND = {"patients": "patient", "devices": "device", "trials": "trial", "jobs": "job", "users": "user",
         "parameter_sets": "parameter set"}


def not_analysed(field: str, trial: Trial, purpose: str) -> Problem:
    """The 409 of a trial whose analysis has not succeeded (yet), naming the request field and
    what only analysed trials can be (`purpose`: "compared", "predicted on")."""
    return Problem(409, "Conflict", f"{field}: trial {trial.id!r} ({trial.filename}) is {trial.status.value}; only "
                   f"analysed trials can be {purpose}", code="trial_not_analyzed", field=field)


def get_owned(session: Session, model: type[T], object_id: str, user: AuthenticatedUser) -> T:
    """The caller's clinic's object with this id; 404 otherwise (also for another clinic's object)."""
    found = crud.owned(session, model, object_id=object_id, clinic_id=user.clinic_id)
    if found is None:
        raise not_found(_KIND.get(model.__tablename__, model.__tablename__), object_id)  # type: ignore[attr-defined]
    return found


async def get_blob_store(services: ServicesDep) -> BlobStore:
    """The process's blob store (async: no I/O)."""
    store = services.extras.get("blob_store")
    if not isinstance(store, BlobStore):
        store = BlobStore(services.settings.blob_dir)
        services.extras["blob_store"] = store
    return store


BlobStoreDep = Annotated[BlobStore, Depends(get_blob_store)]
