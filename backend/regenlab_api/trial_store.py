"""The service's side of a trial's data: which log and which device profile a trial stands for
(`trial_ref`, the one place that decides it), and the process's `TrialStore` over the
deployment's data directory (blobs and decoded columns, shared with the workers)."""

from __future__ import annotations

import threading
from pathlib import Path

from sqlalchemy.orm import Session

from regenlab_core import TrialSamples
from regenlab_core.logio import ReadLimits, read_trial
from regenlab_schema import DeviceProfile
from regenlab_schema.jobs import TrialRef
from regenlab_worker.storage import TrialStore

from .config import Settings
from .models import Device, Trial


_PARSING = threading.BoundedSemaphore(1)


def device_profile(device: Device | None) -> DeviceProfile | None:
    """The profile a trial of this device applies; None (no device): the log's own record."""
    return DeviceProfile.read_stored(device.profile) if device is not None else None


def trial_ref(session: Session, trial: Trial) -> TrialRef:
    """The trial's log and the profile its analysis applies: its device's, if the upload named
    one (and it still exists), else the log's own record."""
    device = session.get(Device, trial.device_id) if trial.device_id is not None else None
    return TrialRef(blob_sha256=trial.blob_sha256, filename=trial.filename, device=device_profile(device))


def read_log(path: Path, *, name: str, device: DeviceProfile | None, limits: ReadLimits) -> TrialSamples:
    """`read_trial` for the API: one log at a time in a process, since each may take up to
    `limits.peak_bytes` (and, the parse holding the GIL, several at once finish no sooner)."""
    with _PARSING:
        return read_trial(path, device=device, name=name, limits=limits)


def trial_store(settings: Settings) -> TrialStore:
    """The data directory's store, reading logs as the API does (one at a time per process)."""
    return TrialStore(settings.regenlab_data_dir, read=read_log)
