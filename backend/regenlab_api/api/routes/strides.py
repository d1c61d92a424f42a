"""`GET /api/trials/{trial_id}/strides`: the stored stride records as JSON (gzip when accepted)
or CSV, cached per results version with an ETag per representation.  `api.fast_paths`
answers the common cached case without FastAPI, with the helpers defined here."""

from __future__ import annotations

import csv
import gzip
import io
from typing import Annotated, Any, Literal

import orjson
from fastapi import APIRouter, Query, Request, Response

from ... import crud
from ...problems import not_found
from ...schemas import StridesOut
from ..deps import CanRead, ServicesDep, SessionDep

router = APIRouter(prefix="/trials", tags=["trials"])


StridesFormat = Literal["json", "csv"]


def strides_variant(output_format: str, accept_encoding: str) -> str:
    """Which cached body answers: "csv", "json.gz" (the client accepts gzip) or "json"."""
    if output_format == "csv":
        return "csv"
    return "json.gz" if "gzip" in accept_encoding else "json"


def strides_headers(trial_id: str, version: int, output_format: str, variant: str) -> dict[str, str]:
    """The headers of a strides answer (200 or 304): an ETag per results version and variant
    (a gzip body is another representation, RFC 9110 8.8.3), and the cache, encoding and
    download headers of the variant."""
    headers = {"ETag": f'"{trial_id}-{version}-{variant}"', "Cache-Control": "private, no-cache"}
    if variant == "csv":
        headers["Content-Disposition"] = f'attachment; filename="{trial_id}-strides.csv"'
    else:
        headers["Vary"] = "Accept-Encoding"
        if variant == "json.gz":
            headers["Content-Encoding"] = "gzip"
    return headers


_NOT_MODIFIED_HEADERS = ("ETag", "Cache-Control", "Vary")


def etag_matches(if_none_match: str | None, etag: str) -> bool:
    """If-None-Match against our ETag with the weak comparison RFC 9110 13.1.2 prescribes:
    a list of tags, W/ prefixes and "*" are understood."""
    if not if_none_match:
        return False
    tags = [tag.strip() for tag in if_none_match.split(",")]
    return "*" in tags or etag in (tag.removeprefix("W/") for tag in tags)


def not_modified_headers(headers: dict[str, str]) -> dict[str, str]:
    """What a 304 repeats of the 200's headers (RFC 9110 15.4.5): validator and caching fields only."""
    return {name: value for name, value in headers.items() if name in _NOT_MODIFIED_HEADERS}


STRIDES_MEDIA_TYPES = {"csv": "text/csv; charset=utf-8", "json": "application/json", "json.gz": "application/json"}


def strides_cache_key(trial_id: str, version: int, variant: str) -> tuple[str, int, str]:
    """The response-cache key of one body: a new results version never meets an old body."""
    return (trial_id, version, variant)


@router.get("/{trial_id}/strides", responses={200: {
    "model": StridesOut,
    "description": "The core's stride records; `?format=csv` gives one row per stride, phases flattened as "
                   "phase.field",
    "content": {"text/csv": {"schema": {"type": "string"}}}}})
def get_strides(trial_id: str, request: Request, user: CanRead, session: SessionDep, services: ServicesDep,
                output_format: Annotated[StridesFormat, Query(alias="format")] = "json") -> Response:
    """The trial's stride records.  Bodies are cached per results version and carry an ETag.
    (`api.fast_paths` answers the common cached case of this route without FastAPI.)"""
    version = crud.trial_results_version(session.connection(), trial_id=trial_id, clinic_id=user.clinic_id)
    if version is None:
        raise not_found("trial", trial_id)
    variant = strides_variant(output_format, request.headers.get("accept-encoding", ""))
    headers = strides_headers(trial_id, version, output_format, variant)
    if etag_matches(request.headers.get("if-none-match"), headers["ETag"]):
        return Response(status_code=304, headers=not_modified_headers(headers))

    def rows() -> list[str]:
        return crud.stride_json_rows(session, trial_id=trial_id, clinic_id=user.clinic_id) or []

    def build() -> bytes:
        if variant == "csv":
            return strides_csv([orjson.loads(row) for row in rows()]).encode()
        if variant == "json.gz":
            # 1,000 strides are ~1.4 MB of JSON; compressed once per results version, sent many times
            return gzip.compress(strides_json(rows()), compresslevel=6, mtime=0)
        return strides_json(rows())

    body = services.response_cache.get_or_build(strides_cache_key(trial_id, version, variant), build)
    return Response(body, media_type=STRIDES_MEDIA_TYPES[variant], headers=headers)


def strides_json(rows: list[str]) -> bytes:
    """The `{"strides": [...]}` body from records already stored as JSON text."""
    return b'{"strides":[' + ",".join(rows).encode() + b"]}"


def strides_csv(records: list[dict[str, Any]]) -> str:
    """One row per stride; `flags` joined by ';', phase fields flattened as `phase.field`."""
    out = io.StringIO()
    if not records:
        return ""
    top = [name for name in records[0] if name != "phases"]
    phased = [f"{phase}.{name}" for phase, values in records[0].get("phases", {}).items() for name in values]
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(top + phased)
    for record in records:
        row = [";".join(record[name]) if name == "flags" else record.get(name) for name in top]
        phases = record.get("phases", {})
        row += [phases.get(column.split(".", 1)[0], {}).get(column.split(".", 1)[1]) for column in phased]
        writer.writerow(["" if value is None else value for value in row])
    return out.getvalue()
