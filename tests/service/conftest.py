"""Registers the service fixtures; they and the helpers tests import live in `service_support`."""

from service_support import *  # noqa: F401,F403
from service_support import _cheap_password_hashing  # noqa: F401
