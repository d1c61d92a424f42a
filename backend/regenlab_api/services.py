"""The long-lived parts of one API process, built from settings by the app factory."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from .auth_cache import TokenCache
from .login_throttle import LoginThrottle
from .config import Settings
from .prediction_cache import PredictionBases
from .response_cache import ResponseCache


class JobRunner(Protocol):
    """What the API needs of the job system (implemented in `regenlab_api.jobs`)."""

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def notify(self) -> None:
        """A job was queued or cancelled: look at the queue now rather than at the next tick."""


@dataclass
class Services:
    """What every request of one API process shares; `token_cache` follows the settings' TTL."""

    settings: Settings
    engine: Engine
    session_factory: sessionmaker[Session]
    job_runner: JobRunner | None = None
    response_cache: ResponseCache = field(default_factory=ResponseCache)
    prediction_bases: PredictionBases = field(default_factory=PredictionBases)
    extras: dict[str, object] = field(default_factory=dict)
    viewer: Any = None  #: the viewer sessions: a `viewer.hub.ViewerHub` or `viewer.process.RemoteViewer`
    token_cache: TokenCache = field(init=False)
    login_throttle: LoginThrottle = field(init=False)

    def wake_jobs(self) -> None:
        """A job was queued or cancelled: this process's job runner, if it has one, looks now."""
        if self.job_runner is not None:
            self.job_runner.notify()

    def __post_init__(self) -> None:
        self.token_cache = TokenCache(self.settings.regenlab_auth_cache_ttl_s)
        self.login_throttle = LoginThrottle(self.engine, self.settings.regenlab_login_max_failures,
                                            self.settings.regenlab_login_window_s)
