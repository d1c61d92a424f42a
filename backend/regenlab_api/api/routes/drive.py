"""The drive designer: passive PWM braking of a motor (dissertation chapters 3–4) as plot data.

Every route computes from its request body alone (no clinic objects) with the core's
`regenlab_core.pwm` functions.  The work is CPU-bound, so the routes are plain `def` (run in
the threadpool); request sizes are bounded in `drive_schemas`, at most `COMPUTE_SLOTS`
computations run at once, and bodies are cached per request hash in the response cache.
"""

from __future__ import annotations

import gzip
import hashlib
import math
import re
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict
from typing import Annotated, Any, Literal

import orjson
from fastapi import APIRouter, Query, Request, Response
from pydantic import BaseModel

from regenlab_core import ParameterError
from regenlab_core.pwm import lookup, surfaces
from regenlab_core.pwm import metrics as pwm_metrics
from regenlab_core.pwm.damping_emulation import (
    EMULATION_CONTROLLER_PRESETS,
    DampingRig,
    EmulationController,
    EmulationScenario,
)
from regenlab_core.pwm.emulation_linear import (
    default_damping_grid,
    passive_linear_eigenvalues,
    root_locus,
    stability_limit,
)
from regenlab_core.pwm.emulation_sim import simulate_conventional, simulate_passive
from regenlab_core.pwm.emulation_summary import summarize_run
from regenlab_schema import PWM_DRIVE_PRESETS

from ...drive_schemas import (
    ControllerIn,
    DrivePresetOut,
    DrivePresetsOut,
    EmulationCaseOut,
    EmulationIn,
    EmulationOut,
    LookupTableIn,
    LookupTableOut,
    MetricsIn,
    MetricsOut,
    RigIn,
    ScenarioIn,
    SurfaceIn,
    SurfaceOut,
)
from ...problems import Problem
from ...services import Services
from ..deps import CanCompute, CanRead, ServicesDep

router = APIRouter(prefix="/drive", tags=["drive"])

COMPUTE_SLOTS = 2  #: drive computations running at once per API process
COMPUTE_WAIT_S = 20.0  #: how long a request waits for a slot before a 503
COMPUTE_SLOTS_KEY = "drive_compute_slots"  #: where the semaphore lives in `Services.extras`
_JSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY

DRIVE_DESCRIPTIONS = {
    "table3.2": "Table 3.2: Maxon EC22 with an IRFU1018E MOSFET bridge at 24 V, no gear (model validation bench)",
    "table4.1": "Table 4.1: EC-4pole 22 with a 72.1:1 gearhead at 16 V (damping-emulation rig)",
}
EMULATION_CASES = (
    EmulationCaseOut(id="fig4.4", controller_preset="moderate",
                     description="Fig 4.4: constant B = 1.4 N·m·s/rad at 5 Hz, moderate gains",
                     scenario=ScenarioIn(damping_nms_rad=1.4, damping_after_nms_rad=1.4, step_time_s=None)),
    EmulationCaseOut(id="fig4.5", controller_preset="high",
                     description="Fig 4.5: B steps 0.1 → 1.5 N·m·s/rad at t = 1 s, 5 Hz, gains too high",
                     scenario=ScenarioIn()),
)


# --- shared plumbing --------------------------------------------------------------------


@contextmanager
def _section(section: str) -> Iterator[None]:
    """Core ParameterErrors about one part of the request name its field (`section.parameter`);
    `problems` turns every core error into its 422."""
    try:
        yield
    except ParameterError as error:
        raise error.within(section) from None


@contextmanager
def compute_slot(services: Services, what: str = "the drive designer") -> Iterator[None]:
    """One of the process's COMPUTE_SLOTS (shared by the synchronous designers); 503 naming `what`
    when none frees up within COMPUTE_WAIT_S."""
    slots = services.extras.setdefault(COMPUTE_SLOTS_KEY, threading.BoundedSemaphore(COMPUTE_SLOTS))
    assert isinstance(slots, threading.BoundedSemaphore)
    if not slots.acquire(timeout=COMPUTE_WAIT_S):
        raise Problem(503, "Busy", f"{what} is busy with other computations; try again in a few seconds",
                      code="drive_busy")
    try:
        yield
    finally:
        slots.release()


def _finite_or_none(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def _request_key(route: str, body: BaseModel, variant: str = "") -> tuple[str, str, str]:
    digest = hashlib.sha256(body.model_dump_json().encode()).hexdigest()
    return ("drive", route, digest + variant)


def _cached(services: Services, key: tuple[str, str, str], build: Callable[[], bytes]) -> bytes:
    def guarded() -> bytes:
        with compute_slot(services):
            return build()

    return services.response_cache.get_or_build(key, guarded)


def _json_response(request: Request, services: Services, route: str, body: BaseModel,
                   build: Callable[[], dict[str, Any]]) -> Response:
    """The JSON body of `build()`, cached per request; gzip-compressed when the client accepts it
    (only the variant asked for is kept, so the drive bodies take little of the shared cache)."""
    packed = "gzip" in request.headers.get("accept-encoding", "")
    headers = {"Cache-Control": "private, no-cache", "Vary": "Accept-Encoding"}

    def encoded() -> bytes:
        content = orjson.dumps(build(), option=_JSON_OPTIONS)
        return gzip.compress(content, compresslevel=6, mtime=0) if packed else content

    content = _cached(services, _request_key(route, body, ".json.gz" if packed else ".json"), encoded)
    if packed:
        headers["Content-Encoding"] = "gzip"
    return Response(content, media_type="application/json", headers=headers)


# --- presets ----------------------------------------------------------------------------


@router.get("/presets", response_model=DrivePresetsOut)
def presets(_user: CanRead) -> DrivePresetsOut:
    """The built-in drive parameter sets, emulation controller gains and the Figs 4.4–4.5 cases."""
    return DrivePresetsOut(
        drives=[DrivePresetOut(id=name, description=DRIVE_DESCRIPTIONS.get(name, name), params=params)
                for name, params in PWM_DRIVE_PRESETS.items()],
        controllers={name: ControllerIn(**asdict(gains)) for name, gains in EMULATION_CONTROLLER_PRESETS.items()},
        emulation_cases=list(EMULATION_CASES),
        rig=RigIn(),
    )


# --- Figs 3.4 and 4.12 ------------------------------------------------------------------


def surface_data(body: SurfaceIn) -> dict[str, Any]:
    """Fig 3.4 (`damping_surface`) and Fig 4.12 (`torque_velocity_region`) for one request."""
    surface = surfaces.damping_surface(
        body.drive, omega_max_rad_s=body.omega_max_rad_s, omega_points=body.omega_points,
        duty_points=body.duty_points, boundary_points=body.boundary_points)
    region = surfaces.torque_velocity_region(
        body.drive, output_speed_max_rad_s=body.output_speed_max_rad_s, speed_points=body.speed_points,
        duty_levels=body.duty_levels)
    return {"surface": surface.to_dict(), "torque_velocity": region.to_dict()}


@router.post("/surface", response_model=SurfaceOut)
def surface(body: SurfaceIn, request: Request, _user: CanCompute, services: ServicesDep) -> Response:
    """z(u, ω) with its regime boundary (Fig 3.4) and the passively reachable torque–velocity
    region at the gear output with duty contours (Fig 4.12)."""
    return _json_response(request, services, "surface", body, lambda: surface_data(body))


# --- Fig 3.5 ----------------------------------------------------------------------------


def metrics_data(body: MetricsIn) -> dict[str, Any]:
    """S_R, S_L, S_P at ω_D and the Fig 3.5 sweeps around the requested drive."""
    drive, speed = body.drive, body.omega_design_rad_s
    design = pwm_metrics.controllability_metrics(drive, speed)
    voltage = pwm_metrics.supply_voltage_sweep(drive, pwm_frequency_hz=drive.pwm_frequency_hz,
                                               omega_design_rad_s=speed)
    frequency = pwm_metrics.pwm_frequency_sweep(drive, supply_voltage_v=drive.supply_voltage_v,
                                                omega_design_rad_s=speed)
    return {"design": design.to_dict(), "supply_voltage": voltage.to_dict(), "pwm_frequency": frequency.to_dict()}


@router.post("/metrics", response_model=MetricsOut)
def metrics(body: MetricsIn, request: Request, _user: CanCompute, services: ServicesDep) -> Response:
    """Range, linearity and generation scores (3.22)–(3.25) at ω_D, and their sweeps over supply
    voltage (1–48 V) and PWM frequency (50 Hz–200 kHz) with the other parameters kept (Fig 3.5)."""
    return _json_response(request, services, "metrics", body, lambda: metrics_data(body))


# --- Figs 4.3–4.5 -----------------------------------------------------------------------


def emulation_inputs(body: EmulationIn) -> tuple[DampingRig, EmulationController, EmulationScenario]:
    """The core's rig, controller and scenario for a request (the preset `high` by default)."""
    with _section("rig"):
        rig = DampingRig(**body.rig.model_dump())
    with _section("controller"):
        if body.controller is not None:
            controller = EmulationController(**body.controller.model_dump())
        else:
            controller = EMULATION_CONTROLLER_PRESETS[body.controller_preset or "high"]
    with _section("scenario"):
        scenario = EmulationScenario(**body.scenario.model_dump())
    return rig, controller, scenario


def decimation(duration_s: float, output_step_s: float, max_points: int) -> int:
    """Keep every k-th sample so that a run of `duration_s` gives at most `max_points` samples."""
    samples = math.floor(duration_s / output_step_s + 0.5) + 1
    return max(1, math.ceil(samples / max_points))


def _summary(run: Any, rig: DampingRig) -> dict[str, Any]:
    summary = summarize_run(run, rig)
    out = asdict(summary)
    out["final_amplitude_ratio"] = summary.final_amplitude_ratio
    return {name: _finite_or_none(value) if isinstance(value, float) else value for name, value in out.items()}


def emulation_data(body: EmulationIn) -> dict[str, Any]:
    """Conventional and passive runs (decimated), their summaries, root locus, B_crit and B_MAX."""
    rig, controller, scenario = emulation_inputs(body)
    drive = body.drive
    every = decimation(scenario.duration_s, scenario.output_step_s, body.max_points)
    conventional = simulate_conventional(drive, rig, controller, scenario)
    passive = simulate_passive(drive, rig, controller, scenario)
    locus = root_locus(default_damping_grid(drive, body.locus_points), drive, rig, controller)
    b_crit = stability_limit(drive, rig, controller)
    passive_poles = passive_linear_eigenvalues(drive, rig, controller)
    return {
        "controller": asdict(controller),
        "b_max_nms_rad": drive.output_winding_short_circuit_damping_nms_rad,
        "b_crit_nms_rad": _finite_or_none(b_crit),
        "decimation": every,
        "conventional": {"trace": conventional.to_dict(every=every), "summary": _summary(conventional, rig)},
        "passive": {"trace": passive.to_dict(every=every), "summary": _summary(passive, rig)},
        "root_locus": locus.to_dict(),
        "passive_pole_real_per_s": passive_poles.real.tolist(),
    }


@router.post("/emulation", response_model=EmulationOut)
def emulation(body: EmulationIn, request: Request, _user: CanCompute, services: ServicesDep) -> Response:
    """Damping emulation with conventional (complementary) and passive switching under a
    sinusoidal torque (Figs 4.4–4.5), the root locus of (4.10) over B (Fig 4.3) with its
    stability limit B_crit, and the short-circuit limit B_MAX.  Runs last at most 3 s."""
    return _json_response(request, services, "emulation", body, lambda: emulation_data(body))


# --- lookup table (4.15) ----------------------------------------------------------------


def build_table(body: LookupTableIn) -> lookup.FeedforwardTable:
    """The section 4.4.2 feedforward (plane + table) at the requested resolution."""
    with _section("resolution"):
        axes = lookup.TableAxes(**body.resolution.model_dump())
        return lookup.build_table(body.drive, axes)


def table_filename(drive_name: str, extension: str) -> str:
    """`regenlab-feedforward-<name>.<ext>`, the name reduced to filename-safe characters."""
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", drive_name).strip("-.") or "drive"
    return f"regenlab-feedforward-{slug}.{extension}"


@router.post("/lookup-table", response_model=LookupTableOut, responses={200: {
    "description": "The table as a download: JSON (`?format=json`) or a C99 header (`?format=c`)",
    "content": {"text/x-c": {"schema": {"type": "string"}}}}})
def lookup_table(body: LookupTableIn, _user: CanCompute, services: ServicesDep,
                 output_format: Annotated[Literal["json", "c"], Query(alias="format")] = "json") -> Response:
    """Plane fit and discontinuous-regime duty table of the feedforward (4.15), with its error
    report against the averaged model (JSON field `report`, and the C header's comment)."""
    if output_format == "c":
        content = _cached(services, _request_key("lookup", body, ".h"),
                          lambda: lookup.to_c_header(build_table(body)).encode())
        media_type, extension = "text/x-c; charset=utf-8", "h"
    else:
        content = _cached(services, _request_key("lookup", body, ".json"),
                          lambda: orjson.dumps(lookup.table_to_dict(build_table(body)), option=_JSON_OPTIONS))
        media_type, extension = "application/json", "json"
    disposition = f'attachment; filename="{table_filename(body.drive.name, extension)}"'
    return Response(content, media_type=media_type,
                    headers={"Content-Disposition": disposition, "Cache-Control": "private, no-cache"})
