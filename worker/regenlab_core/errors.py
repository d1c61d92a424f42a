"""RegenLab core errors: one base, each carrying where the problem is."""

from __future__ import annotations

from typing import Any


class RegenLabError(Exception):
    """Base of every error the core raises on purpose."""


class ParameterError(RegenLabError, ValueError):
    """A parameter is out of its valid range; `parameter` names it, `message` says what is wrong."""

    def __init__(self, parameter: str, message: str) -> None:
        self.parameter = parameter
        self.message = message
        super().__init__(f"{parameter}: {message}")

    def within(self, section: str) -> "ParameterError":
        """The same error with `parameter` prefixed by the enclosing `section` (`section.parameter`)."""
        return ParameterError(f"{section}.{self.parameter}", self.message)


class LogFormatError(RegenLabError, ValueError):
    """A trial log cannot be read.

    `code` is a stable machine-readable name of the problem (for example ``truncated``,
    ``crc_mismatch``, ``missing_field``); `where` holds the place: any of ``file``,
    ``byte``, ``chunk``, ``channel``, ``field``, ``t_s``, ``line``.
    """

    def __init__(self, code: str, message: str, **where: Any) -> None:
        self.code = code
        self.detail = message
        self.where = {key: value for key, value in where.items() if value is not None}
        place = ", ".join(f"{key} {value}" for key, value in self.where.items())
        super().__init__(f"{message} ({place})" if place else message)


class LogTooLargeError(LogFormatError):
    """Reading a log would take more than one of the reader's limits allows (`ReadLimits`).

    The log may be valid; it is refused before the memory is taken.  `where` holds the
    place as for any `LogFormatError` plus the limit: ``limit_bytes`` (with ``declared_bytes``
    or ``length_bytes``, what exceeded it) or ``limit_samples``.
    """
