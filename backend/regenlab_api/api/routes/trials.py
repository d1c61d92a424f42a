"""Trials: streamed uploads into the blob store, listing, stride records, plot-ready time series."""

from __future__ import annotations

import csv
import gzip
import io
import math
from dataclasses import dataclass, field
from pathlib import PurePosixPath
from typing import Annotated, Any, Literal

import numpy as np
import orjson
from fastapi import APIRouter, Query, Request, Response
from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from regenlab_core.energy import power_signals
from regenlab_schema import DeviceProfile

from ... import crud
from ...auth_cache import AuthenticatedUser
from ...blobs import BlobStore, StagedBlob, UploadTooLarge
from ...column_cache import ColumnCache
from ...db import session_scope
from ...display_text import clean_display_text
from ...models import Blob, Device, Patient, Trial
from ...problems import Problem, not_found
from ...schemas import StridesOut, TimeseriesOut, TrialDetailOut, TrialSummaryOut, UploadOut
from ...services import Services
from ..deps import BlobStoreDep, CanRead, CanUpload, ServicesDep, SessionDep, get_owned

router = APIRouter(prefix="/trials", tags=["trials"])

FORM_FIELDS = ("patient_id", "device_id")
FORM_FIELD_MAX_BYTES = 256
FORM_OVERHEAD_BYTES = 64 * 1024  # boundaries, part headers and the small fields


def _invalid(field_name: str, detail: str, code: str = "invalid_request") -> Problem:
    return Problem(422, "Invalid request", f"{field_name}: {detail}", code=code, field=field_name)


# --- upload -----------------------------------------------------------------------------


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
                raise _invalid("file", "send exactly one file part", "duplicate_file")
            self.filename = _clean_filename(options.get(b"filename", b"").decode("utf-8", "replace"))
            self.staged = self.store.stage(max_bytes=self.max_bytes)
        elif name not in FORM_FIELDS:
            raise _invalid(name or "(unnamed part)", f"unknown form field; expected file, {', '.join(FORM_FIELDS)}",
                           "unknown_field")
        self._part = name

    def _data(self, data: bytes, start: int, end: int) -> None:
        if self._part == "file":
            assert self.staged is not None
            self.staged.write(data[start:end])
            return
        self._buffer += data[start:end]
        if len(self._buffer) > FORM_FIELD_MAX_BYTES:
            raise _invalid(str(self._part), f"longer than {FORM_FIELD_MAX_BYTES} bytes")

    def _end(self) -> None:
        if self._part in FORM_FIELDS:
            try:
                self.fields[self._part] = self._buffer.decode("utf-8").strip()
            except UnicodeDecodeError:
                raise _invalid(self._part, "not UTF-8 text") from None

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
            raise _invalid("file", "no file part in the form", "missing_file")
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
                max_attempts=services.settings.regenlab_job_max_attempts, columns=column_cache(services))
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
    if services.job_runner is not None:
        services.job_runner.notify()
    return out


# --- reading ----------------------------------------------------------------------------


def _summary_fields(trial: Trial, job_id: str | None) -> dict[str, Any]:
    return {"id": trial.id, "filename": trial.filename, "status": trial.status.value, "uploaded_at": trial.uploaded_at,
            "patient_id": trial.patient_id, "device_id": trial.device_id, "n_strides": trial.n_strides,
            "job_id": job_id}


@router.get("", response_model=list[TrialSummaryOut])
def list_trials(user: CanRead, session: SessionDep) -> list[TrialSummaryOut]:
    trials = crud.list_trials(session, clinic_id=user.clinic_id)
    jobs = crud.latest_job_ids(session, [trial.id for trial in trials])
    return [TrialSummaryOut(**_summary_fields(trial, jobs.get(trial.id))) for trial in trials]


@router.get("/{trial_id}", response_model=TrialDetailOut)
def get_trial(trial_id: str, user: CanRead, session: SessionDep) -> TrialDetailOut:
    trial = get_owned(session, Trial, trial_id, user)
    blob = session.get(Blob, trial.blob_sha256)
    return TrialDetailOut(**_summary_fields(trial, crud.latest_job_ids(session, [trial.id]).get(trial.id)),
                          summary=trial.summary, warnings=trial.warnings, error=trial.error,
                          blob_sha256=trial.blob_sha256, size_bytes=blob.size_bytes if blob else 0)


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


# --- time series ------------------------------------------------------------------------


def column_cache(services: Services) -> ColumnCache:
    """The decoded-column cache of the deployment's data directory (see `column_cache`)."""
    return ColumnCache.in_data_dir(services.settings.regenlab_data_dir)


def load_columns(services: Services, store: BlobStore, sha256: str, filename: str) -> dict[str, np.ndarray]:
    """The numeric columns of a blob (t_s included), memory-mapped from the decoded-column cache.

    The upload stored them; a blob without an entry (uploaded before the cache existed) is
    parsed once here and its entry written, into a temporary directory renamed into place.
    """
    columns = column_cache(services)
    found = columns.numeric(sha256)
    if found is None:
        samples = crud.read_log(store.path(sha256), filename=filename, device=None,
                                limits=services.settings.read_limits)
        columns.store(sha256, samples, device_is_the_logs=True)
        found = columns.numeric(sha256)
    if found is None:
        raise Problem(503, "Service unavailable", "the decoded columns of this log cannot be stored; try again",
                      code="column_cache_unavailable")
    return found


def decimate_min_max(t_s: np.ndarray, signals: dict[str, np.ndarray], max_points: int
                     ) -> tuple[np.ndarray, dict[str, np.ndarray], int]:
    """At most `max_points` points per signal that keep every bucket's minimum and maximum.

    The samples are cut into buckets of equal count; each bucket yields two points, at its
    first and last sample time, carrying its extremes in the order they occur.  A plot
    of the result has the same envelope as one of every sample.
    """
    n = t_s.shape[0]
    if n <= max_points:
        return np.asarray(t_s), {name: np.asarray(values) for name, values in signals.items()}, 1
    size = -(-n // (max_points // 2))
    n_buckets = -(-n // size)
    first = np.arange(n_buckets) * size
    last = np.minimum(first + size - 1, n - 1)
    t_out = np.column_stack([t_s[first], t_s[last]]).ravel()
    rows = np.arange(n_buckets)
    out = {}
    for name, values in signals.items():
        padded = np.concatenate([values, np.repeat(values[-1:], n_buckets * size - n)]).reshape(n_buckets, size)
        at_min, at_max = padded.argmin(axis=1), padded.argmax(axis=1)
        low, high = padded[rows, at_min], padded[rows, at_max]
        min_first = at_min <= at_max
        out[name] = np.column_stack([np.where(min_first, low, high), np.where(min_first, high, low)]).ravel()
    return t_out, out, size


def _window(t_s: np.ndarray, t0: float | None, t1: float | None) -> tuple[int, int, float, float]:
    for name, value in (("t0", t0), ("t1", t1)):
        if value is not None and not math.isfinite(value):
            raise _invalid(name, "must be a finite time [s]")
    start = float(t_s[0]) if t0 is None else t0
    end = float(t_s[-1]) if t1 is None else t1
    if end < start:
        raise _invalid("t1", f"the window ends ({end} s) before it starts ({start} s)")
    lo, hi = int(np.searchsorted(t_s, start, "left")), int(np.searchsorted(t_s, end, "right"))
    return lo, hi, start, end


DERIVED_POWERS_W = ("joint_power_w", "motor_power_w", "electrical_power_w", "battery_power_w")
_POWER_INPUTS = ("knee_angle_rad", "knee_velocity_rad_s", "motor_current_a", "battery_current_a", "battery_voltage_v")


def _log_device(services: Services, store: BlobStore, sha256: str, filename: str) -> DeviceProfile:
    """The log's own device profile: from the cache, else (the upload named a device, so the
    log's record was never read) from one parse of the blob, remembered in the cache."""
    columns = column_cache(services)
    device = columns.log_device(sha256)
    if device is None:
        samples = crud.read_log(store.path(sha256), filename=filename, device=None,
                                limits=services.settings.read_limits)
        columns.store(sha256, samples, device_is_the_logs=True)
        device = samples.device
    return device


def with_derived_powers(columns: dict[str, np.ndarray], lo: int, hi: int, device: DeviceProfile) -> dict[str, np.ndarray]:
    """The window's columns plus P_K (5.1), P_M, P_E (5.3) and battery V·I [W], computed by the
    core exactly as the stride energies integrate them."""
    window = {name: np.asarray(values[lo:hi]) for name, values in columns.items()}
    if not all(name in window for name in _POWER_INPUTS):
        return window
    powers = power_signals(window["knee_angle_rad"], window["knee_velocity_rad_s"], window["motor_current_a"], device.drive)
    window["joint_power_w"] = powers.joint_w
    window["motor_power_w"] = powers.motor_w
    window["electrical_power_w"] = powers.electrical_w
    window["battery_power_w"] = window["battery_voltage_v"] * window["battery_current_a"]
    return window


def _pick_fields(columns: dict[str, np.ndarray], fields: str | None) -> list[str]:
    available = [name for name in columns if name != "t_s"]
    if not fields:
        return available
    wanted = [name.strip() for name in fields.split(",") if name.strip()]
    unknown = [name for name in wanted if name not in columns or name == "t_s"]
    if unknown:
        raise _invalid("fields", f"no numeric signal {', '.join(map(repr, unknown))} in this log; "
                                 f"available: {', '.join(available)}", "unknown_field")
    return wanted


def _owned_trial(session: Session, trial_id: str, user: AuthenticatedUser) -> tuple[str, str, DeviceProfile | None]:
    trial = get_owned(session, Trial, trial_id, user)
    device = session.get(Device, trial.device_id) if trial.device_id else None
    profile = DeviceProfile.model_validate(device.profile) if device is not None else None
    return trial.blob_sha256, trial.filename, profile


@router.get("/{trial_id}/timeseries", response_model=TimeseriesOut)
def get_timeseries(
    trial_id: str, user: CanRead, session: SessionDep, services: ServicesDep, store: BlobStoreDep,
    t0: Annotated[float | None, Query(description="Window start [s]")] = None,
    t1: Annotated[float | None, Query(description="Window end [s]")] = None,
    max_points: Annotated[int, Query(ge=4, le=200_000, description="Points per signal at most")] = 2000,
    fields: Annotated[str | None, Query(description="Comma-separated signal names; default all numeric")] = None,
) -> Response:
    """Signals of the log in a time window, min/max-decimated for plotting; besides the raw
    columns, `joint_power_w`, `motor_power_w`, `electrical_power_w` and `battery_power_w`."""
    sha256, filename, device = _owned_trial(session, trial_id, user)
    session.close()  # the decode below may take a while; do not hold a connection
    columns = load_columns(services, store, sha256, filename)
    t_all = columns["t_s"]
    lo, hi, start, end = _window(t_all, t0, t1)
    window = with_derived_powers(columns, lo, hi, device or _log_device(services, store, sha256, filename))
    names = _pick_fields(window, fields)
    t_out, signals, decimation = decimate_min_max(window["t_s"], {name: window[name] for name in names}, max_points)
    body = {"t_s": t_out, "signals": signals, "t0": start, "t1": end, "n_total": hi - lo, "decimation": decimation}
    return Response(orjson.dumps(body, option=orjson.OPT_SERIALIZE_NUMPY), media_type="application/json")
