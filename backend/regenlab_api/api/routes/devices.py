"""Devices of the caller's clinic: a name and the prosthesis profile the analysis uses."""

from __future__ import annotations

from fastapi import APIRouter, Response

from ... import crud
from ...models import Device
from ...schemas import DeviceIn, DeviceOut, DevicePatch
from ..deps import CanManageDevices, CanRead, SessionDep, get_owned

router = APIRouter(prefix="/devices", tags=["devices"])


@router.get("", response_model=list[DeviceOut])
def list_devices(user: CanRead, session: SessionDep) -> list[Device]:
    return crud.list_devices(session, clinic_id=user.clinic_id)


@router.post("", response_model=DeviceOut, status_code=201)
def create_device(body: DeviceIn, user: CanManageDevices, session: SessionDep) -> Device:
    device = crud.create_device(session, clinic_id=user.clinic_id, name=body.name, profile=body.profile)
    session.commit()
    return device


@router.get("/{device_id}", response_model=DeviceOut)
def get_device(device_id: str, user: CanRead, session: SessionDep) -> Device:
    return get_owned(session, Device, device_id, user)


@router.patch("/{device_id}", response_model=DeviceOut)
def update_device(device_id: str, body: DevicePatch, user: CanManageDevices, session: SessionDep) -> Device:
    """`profile`, when given, replaces the whole profile (validated as a DeviceProfile)."""
    device = get_owned(session, Device, device_id, user)
    if body.name is not None:
        device.name = body.name
    if body.profile is not None:
        device.profile = body.profile.model_dump(mode="json")
    session.commit()
    return device


@router.delete("/{device_id}", status_code=204)
def delete_device(device_id: str, user: CanManageDevices, session: SessionDep) -> Response:
    """Deletes the device; its trials stay, no longer linked to a device."""
    session.delete(get_owned(session, Device, device_id, user))
    session.commit()
    return Response(status_code=204)
