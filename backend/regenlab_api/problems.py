"""Errors as `application/problem+json` (RFC 9457): one shape for every 4xx/5xx the API returns.

Every error the core raises on purpose (`RegenLabError`) is the client's input the core cannot
compute with, so each maps to a 422 here, once: a trial log it cannot read, a parameter out of
range (shaped like a request validation error, naming the field), or a computation the input
makes fail (a solver budget, say).
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from regenlab_core import LogFormatError, LogTooLargeError, ParameterError, RegenLabError

PROBLEM_JSON = "application/problem+json"


class Problem(Exception):
    """Raise in routes and dependencies; becomes a problem+json response."""

    def __init__(self, status: int, title: str, detail: str, *, code: str | None = None,
                 headers: dict[str, str] | None = None, **extra: Any) -> None:
        super().__init__(detail)
        self.status, self.title, self.detail, self.code, self.extra = status, title, detail, code, extra
        self.headers = headers


def problem_response(status: int, title: str, detail: str, *, headers: dict[str, str] | None = None,
                     **extra: Any) -> JSONResponse:
    body = {"type": "about:blank", "title": title, "status": status, "detail": detail}
    body.update({key: value for key, value in extra.items() if value is not None})
    return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON, headers=headers)


def invalid_field(field: str, message: str) -> JSONResponse:
    """The 422 of one request field, in the shape of a request validation error."""
    return problem_response(422, "Invalid request", f"{field}: {message}", code="invalid_request", field=field,
                            errors=[{"field": field, "message": message}])


def invalid_request(field: str, detail: str, code: str = "invalid_request") -> Problem:
    """A 422 naming the request field a route found wrong."""
    return Problem(422, "Invalid request", f"{field}: {detail}", code=code, field=field)


def not_found(kind: str, object_id: str) -> Problem:
    return Problem(404, "Not found", f"no {kind} with id {object_id!r}", code="not_found")


def install_problem_handlers(app: FastAPI) -> None:
    """Map every error to problem+json once, at the boundary."""

    @app.exception_handler(Problem)
    async def _problem(_request: Request, exc: Problem) -> JSONResponse:
        return problem_response(exc.status, exc.title, exc.detail, code=exc.code, headers=exc.headers, **exc.extra)

    @app.exception_handler(LogFormatError)
    async def _log_format(_request: Request, exc: LogFormatError) -> JSONResponse:
        if isinstance(exc, LogTooLargeError):
            return problem_response(413, "Trial log too large", str(exc), code=exc.code, where=exc.where)
        return problem_response(422, "Unreadable trial log", str(exc), code=exc.code, where=exc.where or None)

    @app.exception_handler(ParameterError)
    async def _parameter(_request: Request, exc: ParameterError) -> JSONResponse:
        return invalid_field(exc.parameter, exc.message)

    @app.exception_handler(RegenLabError)
    async def _core(_request: Request, exc: RegenLabError) -> JSONResponse:
        return problem_response(422, "Computation failed", str(exc), code="computation_failed")

    @app.exception_handler(RequestValidationError)
    async def _validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [
            {"field": ".".join(str(part) for part in error["loc"] if part not in ("body", "query", "path")), "message": error["msg"]}
            for error in exc.errors()
        ]
        detail = "; ".join(f"{error['field'] or '(body)'}: {error['message']}" for error in errors)
        return problem_response(422, "Invalid request", detail, code="invalid_request", errors=errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        title = {401: "Not authenticated", 403: "Forbidden", 404: "Not found", 405: "Method not allowed"}.get(exc.status_code, "Error")
        response = problem_response(exc.status_code, title, str(exc.detail))
        if exc.headers:
            response.headers.update(exc.headers)
        return response
