"""Serving the built browser UI (frontend/dist) at `/`, next to the API under `/api`.

Hashed build outputs under `assets/` never change for a given name, so they are cached for a
year; everything else (index.html, the SPA routes) is revalidated on every load, so a new
build is picked up at once.  Any path that is not a file of the build and not under `/api`
gets index.html: the browser-side router renders the page for that URL.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, PlainTextResponse, Response

from .problems import Problem

DEFAULT_DIST_DIR = Path(__file__).resolve().parents[2] / "frontend" / "dist"
ASSET_CACHE_CONTROL = "public, max-age=31536000, immutable"
PAGE_CACHE_CONTROL = "no-cache"
_API_PREFIX = "api"
_READ_METHODS = ("GET", "HEAD")
_ALL_METHODS = ["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"]


def _inside(dist_dir: Path, relative: str) -> Path | None:
    """The build file named by a URL path, or None when absent or outside the build."""
    if not relative:
        return None
    candidate = (dist_dir / relative).resolve()
    if not candidate.is_relative_to(dist_dir) or not candidate.is_file():
        return None
    return candidate


def _file(path: Path, cache_control: str) -> FileResponse:
    return FileResponse(path, headers={"Cache-Control": cache_control})


def mount_frontend(app: FastAPI, dist_dir: Path | None = None) -> None:
    """Add the UI routes; call after the API router so `/api/...` is matched first."""
    dist = (dist_dir or DEFAULT_DIST_DIR).resolve()
    index = dist / "index.html"

    # Every method, so an unknown /api path is a 404 problem rather than a 405.
    @app.api_route("/{path:path}", methods=_ALL_METHODS, include_in_schema=False)
    def frontend(path: str, request: Request) -> Response:
        if path == _API_PREFIX or path.startswith(_API_PREFIX + "/"):
            raise Problem(404, "Not found", f"no API route /{path}", code="not_found")
        if request.method not in _READ_METHODS:
            raise Problem(405, "Method not allowed", f"{request.method} /{path}: the UI pages are read-only")
        if not index.is_file():
            return PlainTextResponse(
                "The browser UI is not built: run scripts/build-frontend.", status_code=503,
                headers={"Cache-Control": "no-store"},
            )
        found = _inside(dist, path)
        if found is not None:
            hashed = found.is_relative_to(dist / "assets")
            return _file(found, ASSET_CACHE_CONTROL if hashed else PAGE_CACHE_CONTROL)
        if path.startswith("assets/"):
            raise Problem(404, "Not found", f"no UI asset /{path}", code="not_found")
        return _file(index, PAGE_CACHE_CONTROL)
