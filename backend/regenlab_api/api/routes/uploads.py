"""`POST /api/trials`: a trial log streamed into the staging area, validated, then published.

The multipart body is parsed as it arrives: the `file` part goes straight to a staged blob
(never held in memory), the small form fields (`patient_id`, `device_id`) are bounded.
Nothing is stored unless the log reads within the deployment's limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import PurePosixPath
from typing import Any

from fastapi import APIRouter, Request
from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.concurrency import run_in_threadpool

from ... import crud
from ...auth_cache import AuthenticatedUser
from ...blobs import BlobStore, StagedBlob, UploadTooLarge
from ...db import session_scope
from ...display_text import clean_display_text
from ...models import Device, Patient
from ...problems import Problem, invalid_request
from ...schemas import UploadOut
from ...services import Services
from ...trial_store import trial_store
from ..deps import BlobStoreDep, CanUpload, ServicesDep, get_owned

router = APIRouter(prefix="/trials", tags=["trials"])

FORM_FIELDS = ("patient_id", "device_id")
FORM_FIELD_MAX_BYTES = 256
FORM_OVERHEAD_BYTES = 64 * 1024  # boundaries, part headers and the small fields


@dataclass
class _Upload:
    """What a multipart body carried: the staged `file` part and the small form fields."""

    store: BlobStore
    max_bytes: int
    staged: StagedBlob | None = None
    filename: str = "upload"
    fields: dict[str, str] = field(default_factory=dict)
    _headers: dict[str, str] = field(default_factory=dict)
    _header_name: bytearray = field(default_factory=bytearray)
    _header_value: bytearray = field(default_factory=bytearray)
    _part: str | None = None
    _buffer: bytearray = field(default_factory=bytearray)

    def callbacks(self) -> dict[str, Any]:
        return {"on_part_begin": self._begin, "on_header_field": self._name, "on_header_value": self._value,
                "on_header_end": self._header_end, "on_headers_finished": self._headers_done,
                "on_part_data": self._data, "on_part_end": self._end}

    def _begin(self) -> None:
        self._headers, self._part = {}, None
        self._buffer.clear()

    def _name(self, data: bytes, start: int, end: int) -> None:
        self._header_name += data[start:end]

    def _value(self, data: bytes, start: int, end: int) -> None:
        self._header_value += data[start:end]

    def _header_end(self) -> None:
        self._headers[self._header_name.decode("latin-1").lower()] = self._header_value.decode("latin-1")
        self._header_name.clear()
        self._header_value.clear()

    def _headers_done(self) -> None:
        _kind, options = parse_options_header(self._headers.get("content-disposition", ""))
        name = options.get(b"name", b"").decode("utf-8", "replace")
        if name == "file":
            if self.staged is not None:
                raise invalid_request("file", "send exactly one file part", "duplicate_file")
            self.filename = _clean_filename(options.get(b"filename", b"").decode("utf-8", "replace"))
            self.staged = self.store.stage(max_bytes=self.max_bytes)
        elif name not in FORM_FIELDS:
            raise invalid_request(name or "(unnamed part)", f"unknown form field; expected file, {', '.join(FORM_FIELDS)}",
                           "unknown_field")
        self._part = name

    def _data(self, data: bytes, start: int, end: int) -> None:
        if self._part == "file":
            assert self.staged is not None
            self.staged.write(data[start:end])
            return
        self._buffer += data[start:end]
        if len(self._buffer) > FORM_FIELD_MAX_BYTES:
            raise invalid_request(str(self._part), f"longer than {FORM_FIELD_MAX_BYTES} bytes")

    def _end(self) -> None:
        if self._part in FORM_FIELDS:
            try:
                self.fields[self._part] = self._buffer.decode("utf-8").strip()
            except UnicodeDecodeError:
                raise invalid_request(self._part, "not UTF-8 text") from None

    def discard(self) -> None:
        if self.staged is not None:
            self.staged.discard()


def _clean_filename(raw: str) -> str:
    name = PurePosixPath(raw.replace("\\", "/")).name
    name = clean_display_text(name)[:255]
    return name or "upload"


def _check_upload_headers(request: Request, max_bytes: int) -> bytes:
    """The multipart boundary; 415 for another body type, 413 when Content-Length already exceeds the limit."""
    kind, options = parse_options_header(request.headers.get("content-type", ""))
    if kind != b"multipart/form-data" or not options.get(b"boundary"):
        raise Problem(415, "Unsupported media type", "send the log as multipart/form-data with a 'file' part",
                      code="not_multipart")
    length = request.headers.get("content-length", "")
    if length.isdigit() and int(length) > max_bytes + FORM_OVERHEAD_BYTES:
        raise _too_large(max_bytes)
    return options[b"boundary"]


def _too_large(max_bytes: int) -> Problem:
    return Problem(413, "Upload too large", f"file: the upload exceeds the limit of {max_bytes} bytes",
                   code="upload_too_large", field="file", limit_bytes=max_bytes)


async def _receive(request: Request, store: BlobStore, max_bytes: int) -> _Upload:
    """Stream the multipart body: the file part goes to the staging area as it arrives."""
    boundary = _check_upload_headers(request, max_bytes)
    upload = _Upload(store=store, max_bytes=max_bytes)
    parser = MultipartParser(boundary, upload.callbacks())
    try:
        async for chunk in request.stream():
            parser.write(chunk)
        parser.finalize()
        if upload.staged is None:
            raise invalid_request("file", "no file part in the form", "missing_file")
        upload.staged.close()
    except UploadTooLarge:
        upload.discard()
        raise _too_large(max_bytes) from None
    except MultipartParseError as error:
        upload.discard()
        raise Problem(400, "Malformed request", f"the multipart body is malformed: {error}",
                      code="bad_multipart") from None
    except BaseException:
        upload.discard()
        raise
    return upload


def _finish_upload(services: Services, store: BlobStore, upload: _Upload, user: AuthenticatedUser) -> UploadOut:
    assert upload.staged is not None
    try:
        with session_scope(services.session_factory) as session:
            patient_id = upload.fields.get("patient_id") or None
            if patient_id is not None:
                get_owned(session, Patient, patient_id, user)
            device_id = upload.fields.get("device_id") or None
            device = get_owned(session, Device, device_id, user) if device_id is not None else None
            result = crud.ingest_trial(
                session, store=store, staged=upload.staged, clinic_id=user.clinic_id, user_id=user.id,
                filename=upload.filename, limits=services.settings.read_limits, patient_id=patient_id, device=device,
                max_attempts=services.settings.regenlab_job_max_attempts, trial_files=trial_store(services.settings))
            out = UploadOut(trial_id=result.trial.id, job_id=result.job.id, blob_sha256=result.trial.blob_sha256,
                            duplicate=result.duplicate)
    finally:
        upload.discard()  # a no-op once published
    return out


@router.post("", status_code=202, response_model=UploadOut, openapi_extra={"requestBody": {
    "required": True, "content": {"multipart/form-data": {"schema": {
        "type": "object", "required": ["file"], "properties": {
            "file": {"type": "string", "format": "binary", "description": "MCAP or CSV trial log"},
            "patient_id": {"type": "string"}, "device_id": {"type": "string"}}}}}}})
async def upload_trial(request: Request, user: CanUpload, services: ServicesDep, store: BlobStoreDep) -> UploadOut:
    """Upload a trial log.  It is validated before anything is stored; the analysis job is queued."""
    upload = await _receive(request, store, services.settings.regenlab_max_upload_bytes)
    out = await run_in_threadpool(_finish_upload, services, store, upload, user)
    services.wake_jobs()
    return out
