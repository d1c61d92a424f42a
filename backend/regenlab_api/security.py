"""Passwords (argon2id) and opaque access tokens (only their sha256 is stored)."""

from __future__ import annotations

import hashlib
import secrets
from functools import lru_cache

from argon2 import PasswordHasher, profiles
from argon2.exceptions import InvalidHashError, VerificationError

TOKEN_BYTES = 32

# RFC 9106's second recommended option (argon2id, t=3, m=64 MiB, p=4): the first needs 2 GiB per login.
PASSWORD_PROFILE = profiles.RFC_9106_LOW_MEMORY
HASHER = PasswordHasher.from_parameters(PASSWORD_PROFILE)


def hash_password(password: str) -> str:
    return HASHER.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    try:
        return HASHER.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def needs_rehash(password_hash: str) -> bool:
    try:
        return HASHER.check_needs_rehash(password_hash)
    except InvalidHashError:
        return True


@lru_cache(maxsize=4)
def _dummy_hash(hasher_id: int) -> str:
    return HASHER.hash(secrets.token_urlsafe(16))


def burn_verify(password: str) -> None:
    """Spend one verification on nothing, so an unknown email costs as long as a wrong password."""
    verify_password(_dummy_hash(id(HASHER)), password)


def new_token() -> str:
    """An opaque bearer token: 256 random bits, URL-safe."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def token_digest(token: str) -> str:
    """What is stored for a token: its sha256 (hex).  A database leak yields no usable token."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()
