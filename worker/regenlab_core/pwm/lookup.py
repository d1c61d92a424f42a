"""Embedded feedforward of section 4.4.2: a plane for the continuous regime plus a lookup
table of duty cycles for the discontinuous regime, (4.15).

Plane.  In the continuous regime the averaged current is close to that of an ideal averaged
converter, i ≈ (kω − (1 − u)(v_E + 2v_D))/R, which is linear in u and ω; a least-squares
plane i ≈ α1·u + α2·ω + α3 is fitted to the averaged model (3.12) sampled strictly in that
regime (duty cycles 0–1 and speeds 0 to the table's top speed on a 201 × 121 grid, currents
up to `plane_current_max_a`, by default twice the table's top current).  The feedforward is then (4.15): u_FF = (i_REF − α2·ω − α3)/α1,
saturated to [0, 1].  Physically α1 ≈ (v_E + 2v_D)/R > 0, α2 ≈ k/R > 0 and α3 ≈ −α1.

Table.  Rows are desired current magnitudes i_REF (default 0–2 A, 400 rows: steps of
2/399 A = 5.01 mA), columns motor speeds (default 0–1200 rad/s, 130 columns: steps of
1200/129 = 9.30 rad/s), the dissertation's resolution (section 4.4.2).  A cell holds the duty cycle
that gives that current in the discontinuous regime (found by bisection on the monotonic
i_AVG(u) of (3.11) below the build-up threshold of (3.10)), quantised to 1/32767 as the int16
export stores it, or −1 when the current needs the continuous regime or cannot be reached:
"use the plane".  Queries outside the axes use the plane too.  (400 × 130 int16 cells take
104 kB; the dissertation's 56 kB would hold e.g. 400 × 70.)

Evaluation (`lookup`, and the C function of `to_c_header`, the same steps): bilinear
interpolation between the four cells around the query when all four hold duties; otherwise
the nearest cell if it holds a duty; otherwise the plane.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numba
import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams
from regenlab_schema.layouts import NMS_RAD, OLD_NMS_RAD, LayoutStep, layout_version

from ..errors import ParameterError
from .averaged import Regime, SwitchingCircuit, operating_point_kernel, operating_points, regime_boundary_duty

FloatArray = npt.NDArray[np.float64]

#: the int16 export stores duty·DUTY_SCALE; −1 marks "use the plane"
DUTY_SCALE = 32767
USE_PLANE = -1
_OMEGA_FLOOR_RAD_S = 1e-6
_BISECTION_TOL = 1e-10
TABLE_FORMAT = "regenlab.pwm_feedforward_table"
TABLE_FORMAT_VERSION = 2
#: How each older format version of the export becomes the next (`regenlab_schema.layouts`):
#: version 1 spelled the report's N·m·s/rad as `OLD_NMS_RAD`.
TABLE_LAYOUT_STEPS: dict[int, LayoutStep] = {
    1: LayoutStep(renames={("report", branch, f"{stat}_damping_error_{OLD_NMS_RAD}"): f"{stat}_damping_error_{NMS_RAD}"
                           for branch in ("table", "plane") for stat in ("max_abs", "rms")}),
}


@dataclass(frozen=True)
class TableAxes:
    """Uniform table axes: current rows and speed columns, both from 0 by default.

    Steps are (max − min)/(n − 1); the defaults (0–2 A × 400, 0–1200 rad/s × 130) give
    5.01 mA and 9.30 rad/s as in section 4.4.2.
    """

    current_max_a: float = 2.0
    n_current: int = 400
    velocity_max_rad_s: float = 1200.0
    n_velocity: int = 130
    current_min_a: float = 0.0
    velocity_min_rad_s: float = 0.0

    def __post_init__(self) -> None:
        for name, count in (("n_current", self.n_current), ("n_velocity", self.n_velocity)):
            if int(count) != count or not 2 <= count <= 4096:
                raise ParameterError(name, "table size must be an integer within [2, 4096]")
        if not 0.0 <= self.current_min_a < self.current_max_a <= 1e4 or not math.isfinite(self.current_max_a):
            raise ParameterError("current_max_a", "need 0 ≤ current_min_a < current_max_a ≤ 1e4 A")
        if not 0.0 <= self.velocity_min_rad_s < self.velocity_max_rad_s <= 1e6:
            raise ParameterError("velocity_max_rad_s", "need 0 ≤ velocity_min_rad_s < velocity_max_rad_s ≤ 1e6 rad/s")

    @property
    def current_step_a(self) -> float:
        """Row spacing [A]."""
        return (self.current_max_a - self.current_min_a) / (self.n_current - 1)

    @property
    def velocity_step_rad_s(self) -> float:
        """Column spacing [rad/s]."""
        return (self.velocity_max_rad_s - self.velocity_min_rad_s) / (self.n_velocity - 1)

    def currents_a(self) -> FloatArray:
        """The row values i_REF [A]."""
        return np.linspace(self.current_min_a, self.current_max_a, self.n_current)

    def velocities_rad_s(self) -> FloatArray:
        """The column values ω [rad/s]."""
        return np.linspace(self.velocity_min_rad_s, self.velocity_max_rad_s, self.n_velocity)


@dataclass(frozen=True)
class PlaneFit:
    """i ≈ α1·u + α2·ω + α3 over the continuous regime (section 4.4.2), with its residuals."""

    alpha1_a: float  #: A per unit duty
    alpha2_a_s_per_rad: float  #: A per rad/s
    alpha3_a: float  #: A
    max_residual_a: float
    rms_residual_a: float
    points: int
    fit_velocity_max_rad_s: float  #: fit region: speeds 0 to this
    fit_current_max_a: float | None  #: fit region: currents up to this (None: all)

    def duty(self, current_a: npt.ArrayLike, omega_rad_s: npt.ArrayLike) -> FloatArray:
        """(4.15): u_FF = (i_REF − α2·ω − α3)/α1 for magnitudes, saturated to [0, 1]."""
        current = np.abs(np.asarray(current_a, dtype=np.float64))
        speed = np.abs(np.asarray(omega_rad_s, dtype=np.float64))
        return np.clip((current - self.alpha2_a_s_per_rad * speed - self.alpha3_a) / self.alpha1_a, 0.0, 1.0)


def fit_continuous_plane(
    params: PwmDriveParams, *, velocity_max_rad_s: float = 1200.0, plane_current_max_a: float | None = None,
    n_duty: int = 201, n_velocity: int = 121,
) -> PlaneFit:
    """Least-squares plane i ≈ α1·u + α2·ω + α3 (section 4.4.2, used by (4.15)) through the
    averaged current (3.12) sampled strictly in the continuous regime: u in [0, 1] and
    ω in [0, velocity_max_rad_s] on an n_duty × n_velocity grid, optionally only points with
    current ≤ plane_current_max_a [A]."""
    if not velocity_max_rad_s > 0.0:
        raise ParameterError("velocity_max_rad_s", "fit region needs a positive top speed")
    if plane_current_max_a is not None and not plane_current_max_a > 0.0:
        raise ParameterError("plane_current_max_a", "fit region needs a positive current limit")
    duty, speed = np.meshgrid(np.linspace(0.0, 1.0, n_duty), np.linspace(0.0, velocity_max_rad_s, n_velocity))
    points = operating_points(duty, speed, params)
    keep = points.regime == Regime.CONTINUOUS
    if plane_current_max_a is not None:
        keep &= points.avg_current_a <= plane_current_max_a
    if np.count_nonzero(keep) < 3:
        raise ParameterError("velocity_max_rad_s", "too few continuous-regime points to fit the plane")
    design = np.column_stack([duty[keep], speed[keep], np.ones(np.count_nonzero(keep))])
    coefficients, *_ = np.linalg.lstsq(design, points.avg_current_a[keep], rcond=None)
    residual = design @ coefficients - points.avg_current_a[keep]
    return PlaneFit(float(coefficients[0]), float(coefficients[1]), float(coefficients[2]),
                    float(np.max(np.abs(residual))), float(np.sqrt(np.mean(residual**2))), int(keep.sum()),
                    float(velocity_max_rad_s), None if plane_current_max_a is None else float(plane_current_max_a))


@numba.njit(cache=True)
def _fill_table(
    currents: FloatArray, speeds: FloatArray, boundary_duty: FloatArray, boundary_current: FloatArray,
    k: float, inductance_h: float, r_p: float, r_r: float, clamp_v: float, period_s: float, out: FloatArray,
) -> None:
    for column in range(speeds.size):
        speed = max(speeds[column], _OMEGA_FLOOR_RAD_S)
        for row in range(currents.size):
            target = currents[row]
            if boundary_duty[column] <= 0.0 or target > boundary_current[column]:
                out[row, column] = -1.0
                continue
            low, high = 0.0, boundary_duty[column]
            while high - low > _BISECTION_TOL:
                middle = 0.5 * (low + high)
                if operating_point_kernel(middle, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)[0] < target:
                    low = middle
                else:
                    high = middle
            out[row, column] = round(0.5 * (low + high) * DUTY_SCALE) / DUTY_SCALE


def discontinuous_duty_table(params: PwmDriveParams, axes: TableAxes) -> FloatArray:
    """N_current × N_velocity duty cycles giving each row's current (3.11) at each column's
    speed in the discontinuous regime (below the threshold t_N = t_R of (3.10)), quantised to
    1/32767; −1 where that current needs the continuous regime or is out of reach."""
    speeds = axes.velocities_rad_s()
    boundary = regime_boundary_duty(speeds, params)
    boundary_current = operating_points(boundary, speeds, params).avg_current_a
    out = np.empty((axes.n_current, axes.n_velocity))
    k, inductance, r_p, r_r, clamp_v, _supply_v, period = SwitchingCircuit.from_params(params).as_tuple()
    _fill_table(axes.currents_a(), speeds, boundary, boundary_current, k, inductance, r_p, r_r, clamp_v, period, out)
    return out


@dataclass(frozen=True)
class RegionError:
    """Error of the feedforward's resulting current and damping against the averaged model
    ((3.11)/(3.12), (3.15)) over the test points that one branch (table or plane) served."""

    points: int
    max_abs_current_error_a: float
    rms_current_error_a: float
    max_abs_damping_error_nms_rad: float
    rms_damping_error_nms_rad: float
    max_damping_error_fraction_of_max: float  #: |Δz| / z(1, ω)


@dataclass(frozen=True)
class ErrorReport:
    """Accuracy of a table on a test grid `density` times finer than its cells, offset from
    them, restricted to reachable targets inside the axes: one `RegionError` per branch.
    The maxima are sampled on that grid, so other points can exceed them slightly."""

    density: int
    table: RegionError
    plane: RegionError


@dataclass(frozen=True)
class FeedforwardTable:
    """The section 4.4.2 feedforward: axes, the duty table (−1 = use the plane), the plane,
    the parameter set used, and (once measured) its accuracy report."""

    axes: TableAxes
    duty: FloatArray
    plane: PlaneFit
    params: PwmDriveParams
    report: ErrorReport | None = None


def _lookup_with_source(
    table: FeedforwardTable, current_a: npt.ArrayLike, omega_rad_s: npt.ArrayLike,
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    current, speed = np.broadcast_arrays(np.abs(np.asarray(current_a, dtype=np.float64)),
                                         np.abs(np.asarray(omega_rad_s, dtype=np.float64)))
    axes, cells = table.axes, table.duty
    row_f = (current - axes.current_min_a) / axes.current_step_a
    col_f = (speed - axes.velocity_min_rad_s) / axes.velocity_step_rad_s
    inside = (row_f >= 0.0) & (col_f >= 0.0) & (row_f <= axes.n_current - 1) & (col_f <= axes.n_velocity - 1)
    row = np.clip(np.floor(np.where(inside, row_f, 0.0)).astype(np.int64), 0, axes.n_current - 2)
    col = np.clip(np.floor(np.where(inside, col_f, 0.0)).astype(np.int64), 0, axes.n_velocity - 2)
    t_row, t_col = np.where(inside, row_f - row, 0.0), np.where(inside, col_f - col, 0.0)
    q00, q01, q10, q11 = cells[row, col], cells[row, col + 1], cells[row + 1, col], cells[row + 1, col + 1]
    lower, upper = q00 + (q01 - q00) * t_col, q10 + (q11 - q10) * t_col
    bilinear = lower + (upper - lower) * t_row
    all_valid = (q00 >= 0.0) & (q01 >= 0.0) & (q10 >= 0.0) & (q11 >= 0.0)
    nearest = cells[row + (t_row >= 0.5), col + (t_col >= 0.5)]
    from_table = inside & (all_valid | (nearest >= 0.0))
    duty = np.where(all_valid, bilinear, nearest)
    return np.where(from_table, duty, table.plane.duty(current, speed)), from_table


def lookup(table: FeedforwardTable, current_a: npt.ArrayLike, omega_rad_s: npt.ArrayLike) -> FloatArray:
    """u_FF for desired current magnitudes i_REF [A] at motor speeds ω [rad/s], as firmware
    evaluates the section 4.4.2 feedforward: bilinear between four valid cells, else the
    nearest cell if valid, else (and outside the axes) the plane (4.15) saturated to [0, 1]."""
    return _lookup_with_source(table, current_a, omega_rad_s)[0]


def _region_error(current_error: FloatArray, damping_error: FloatArray, damping_max: FloatArray) -> RegionError:
    if current_error.size == 0:
        return RegionError(0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return RegionError(
        points=int(current_error.size),
        max_abs_current_error_a=float(np.max(np.abs(current_error))),
        rms_current_error_a=float(np.sqrt(np.mean(current_error**2))),
        max_abs_damping_error_nms_rad=float(np.max(np.abs(damping_error))),
        rms_damping_error_nms_rad=float(np.sqrt(np.mean(damping_error**2))),
        max_damping_error_fraction_of_max=float(np.max(np.abs(damping_error) / damping_max)),
    )


def query_grid(axes: TableAxes, density: int, offset: float = 0.5) -> tuple[FloatArray, FloatArray]:
    """Query points (i_REF [A], ω [rad/s]) `density` per cell along each axis, shifted by
    `offset` of a sub-step from the cell values; all inside the axes, ω > 0: where the error
    report checks the section 4.4.2 feedforward (4.15) against the averaged model."""
    if int(density) != density or density < 1:
        raise ParameterError("density", "test grid density must be an integer ≥ 1")
    if not 0.0 < offset < 1.0:
        raise ParameterError("offset", "test grid offset must be within (0, 1)")
    rows = axes.current_min_a + (np.arange((axes.n_current - 1) * density) + offset) * axes.current_step_a / density
    cols = axes.velocity_min_rad_s + (np.arange((axes.n_velocity - 1) * density) + offset) * axes.velocity_step_rad_s / density
    current, speed = np.meshgrid(rows, cols[cols > 0.0], indexing="ij")
    return current, speed


def feedforward_error(table: FeedforwardTable, current_a: npt.ArrayLike, omega_rad_s: npt.ArrayLike) -> ErrorReport:
    """Current and damping error of `lookup` against the averaged model (3.11)/(3.12), (3.15)
    at the given query points, for reachable targets (i(0, ω) ≤ i_REF ≤ i(1, ω)) only."""
    current, speed = np.broadcast_arrays(np.asarray(current_a, dtype=np.float64),
                                         np.asarray(omega_rad_s, dtype=np.float64))
    duty, from_table = _lookup_with_source(table, current, speed)
    reached = operating_points(duty, speed, table.params).avg_current_a
    bounds = operating_points(np.array([[0.0], [1.0]]), speed.ravel()[None, :], table.params).avg_current_a
    reachable = ((bounds[0] <= current.ravel()) & (current.ravel() <= bounds[1])).reshape(current.shape)
    k = table.params.torque_constant_nm_per_a
    current_error = reached - current
    damping_error = k * current_error / np.maximum(speed, _OMEGA_FLOOR_RAD_S)
    damping_max = k * bounds[1].reshape(current.shape) / np.maximum(speed, _OMEGA_FLOOR_RAD_S)
    parts = []
    for mask in (reachable & from_table, reachable & ~from_table):
        parts.append(_region_error(current_error[mask], damping_error[mask], damping_max[mask]))
    return ErrorReport(density=0, table=parts[0], plane=parts[1])


def build_table(
    params: PwmDriveParams, axes: TableAxes | None = None, *, plane_current_max_a: float | None = None,
    report_density: int = 3,
) -> FeedforwardTable:
    """The section 4.4.2 feedforward for a parameter set: plane fit for (4.15) over the
    table's speed range, the discontinuous-regime duty table, and its error report on a test
    grid `report_density` times finer than the cells (0 skips the report).

    The plane is fitted to continuous-regime currents up to `plane_current_max_a`, by default
    twice the table's top current: the plane serves the continuous part of the table's range
    and currents just above it, and leaving out the tens of amperes near short circuit cuts
    its error there several-fold.  `math.inf` fits the whole continuous regime.
    """
    axes = axes or TableAxes()
    limit = 2.0 * axes.current_max_a if plane_current_max_a is None else plane_current_max_a
    plane = fit_continuous_plane(params, velocity_max_rad_s=axes.velocity_max_rad_s,
                                 plane_current_max_a=None if math.isinf(limit) else limit)
    table = FeedforwardTable(axes, discontinuous_duty_table(params, axes), plane, params)
    if report_density == 0:
        return table
    current, speed = query_grid(axes, report_density)
    measured = feedforward_error(table, current, speed)
    report = ErrorReport(report_density, measured.table, measured.plane)
    return FeedforwardTable(axes, table.duty, plane, params, report)


def quantised_duty(table: FeedforwardTable) -> npt.NDArray[np.int16]:
    """The duty table as int16 in units of 1/32767, −1 marking "use the plane" (4.15)."""
    return np.where(table.duty >= 0.0, np.rint(table.duty * DUTY_SCALE), USE_PLANE).astype(np.int16)


def table_to_dict(table: FeedforwardTable) -> dict[str, object]:
    """JSON-ready export: axes, int16 duty table with its scale and sentinel, plane
    coefficients of (4.15), units, the parameter set and the error report."""
    axes = table.axes
    return {
        "format": TABLE_FORMAT,
        "format_version": TABLE_FORMAT_VERSION,
        "units": {"current": "A", "velocity": "rad/s", "duty": f"1/{DUTY_SCALE}", "damping": "N·m·s/rad"},
        "duty_scale": DUTY_SCALE,
        "use_plane_sentinel": USE_PLANE,
        "evaluation": "bilinear if all four cells valid, else nearest cell if valid, else plane (4.15)",
        "current_axis": {"min_a": axes.current_min_a, "step_a": axes.current_step_a, "count": axes.n_current,
                         "max_a": axes.current_max_a},
        "velocity_axis": {"min_rad_s": axes.velocity_min_rad_s, "step_rad_s": axes.velocity_step_rad_s,
                          "count": axes.n_velocity, "max_rad_s": axes.velocity_max_rad_s},
        "plane": asdict(table.plane),
        "params": table.params.model_dump(mode="json"),
        "report": asdict(table.report) if table.report is not None else None,
        "duty": quantised_duty(table).tolist(),
    }


def table_from_dict(data: dict[str, object]) -> FeedforwardTable:
    """The section 4.4.2 feedforward (4.15) from its export: the inverse of `table_to_dict` (the
    duties come back at their 1/32767 quantisation); an export of an older format version is
    read with its fields renamed to this one's."""
    version = layout_version(data.get("format_version"))
    if data.get("format") != TABLE_FORMAT or not (version == TABLE_FORMAT_VERSION or version in TABLE_LAYOUT_STEPS):
        raise ParameterError("format", f"expected {TABLE_FORMAT} version 1–{TABLE_FORMAT_VERSION}")
    for step in range(version, TABLE_FORMAT_VERSION):
        try:
            data = TABLE_LAYOUT_STEPS[step].applied(data, "feedforward table")
        except ValueError as error:
            raise ParameterError("report", str(error)) from None
    current_axis, velocity_axis = data["current_axis"], data["velocity_axis"]
    axes = TableAxes(current_max_a=current_axis["max_a"], n_current=current_axis["count"],
                     velocity_max_rad_s=velocity_axis["max_rad_s"], n_velocity=velocity_axis["count"],
                     current_min_a=current_axis["min_a"], velocity_min_rad_s=velocity_axis["min_rad_s"])
    cells = np.asarray(data["duty"], dtype=np.float64)
    if cells.shape != (axes.n_current, axes.n_velocity):
        raise ParameterError("duty", f"table shape {cells.shape} does not match the axes")
    duty = np.where(cells >= 0.0, cells / DUTY_SCALE, -1.0)
    report = data.get("report")
    parsed_report = None
    if report:
        parsed_report = ErrorReport(report["density"], RegionError(**report["table"]), RegionError(**report["plane"]))
    return FeedforwardTable(axes, duty, PlaneFit(**data["plane"]), PwmDriveParams.model_validate(data["params"]),
                            parsed_report)


def _c_float(value: float) -> str:
    return f"{value:.9e}f"


def to_c_header(table: FeedforwardTable, prefix: str = "regenlab_ff") -> str:
    """A C99 header with the section 4.4.2 feedforward: axes as macros, the int16 duty table
    (units 1/32767, −1 = use the plane), plane coefficients of (4.15) as float, and
    `static inline float <prefix>_duty(float i_ref_a, float omega_rad_s)` doing what `lookup` does."""
    if not prefix.isidentifier():
        raise ParameterError("prefix", "C prefix must be a valid identifier")
    axes, plane, upper = table.axes, table.plane, prefix.upper()
    cells = quantised_duty(table)
    rows = ",\n".join("    {" + ",".join(str(int(value)) for value in row) + "}" for row in cells)
    report = table.report
    accuracy = ""
    if report is not None:
        accuracy = (f" * Accuracy vs the averaged model (test grid {report.density}x finer): table cells max |di| "
                    f"{report.table.max_abs_current_error_a:.3g} A, rms {report.table.rms_current_error_a:.3g} A;\n"
                    f" * plane region max |di| {report.plane.max_abs_current_error_a:.3g} A, "
                    f"rms {report.plane.rms_current_error_a:.3g} A.\n")
    return f"""/* Passive-PWM feedforward duty cycle (RegenLab, dissertation section 4.4.2, (4.15)).
 * Motor parameter set: {table.params.name}.  Inputs are magnitudes: i_ref [A], omega [rad/s] at the motor.
 * {upper}_DUTY[row][column]: duty cycle * {DUTY_SCALE} for current row and velocity column,
 * {USE_PLANE} = continuous regime or unreachable: use the plane u = (i - A2*omega - A3) / A1.
 * Evaluation: bilinear if all four surrounding cells are valid, else the nearest cell if valid,
 * else (and outside the axes) the plane, saturated to [0, 1].
{accuracy} */
#ifndef {upper}_H
#define {upper}_H

#include <math.h>
#include <stdint.h>

#define {upper}_N_CURRENT {axes.n_current}
#define {upper}_N_VELOCITY {axes.n_velocity}
#define {upper}_CURRENT_MIN_A {_c_float(axes.current_min_a)}
#define {upper}_CURRENT_STEP_A {_c_float(axes.current_step_a)}
#define {upper}_VELOCITY_MIN_RAD_S {_c_float(axes.velocity_min_rad_s)}
#define {upper}_VELOCITY_STEP_RAD_S {_c_float(axes.velocity_step_rad_s)}
#define {upper}_DUTY_SCALE {DUTY_SCALE}
#define {upper}_USE_PLANE ({USE_PLANE})

static const float {upper}_PLANE_A1 = {_c_float(plane.alpha1_a)}; /* A per unit duty */
static const float {upper}_PLANE_A2 = {_c_float(plane.alpha2_a_s_per_rad)}; /* A per rad/s */
static const float {upper}_PLANE_A3 = {_c_float(plane.alpha3_a)}; /* A */

static const int16_t {upper}_DUTY[{upper}_N_CURRENT][{upper}_N_VELOCITY] = {{
{rows}
}};

static inline float {prefix}_plane(float i, float w)
{{
    float u = (i - {upper}_PLANE_A2 * w - {upper}_PLANE_A3) / {upper}_PLANE_A1;
    return u < 0.0f ? 0.0f : (u > 1.0f ? 1.0f : u);
}}

static inline float {prefix}_duty(float i_ref_a, float omega_rad_s)
{{
    const float i = fabsf(i_ref_a), w = fabsf(omega_rad_s);
    const float fr = (i - {upper}_CURRENT_MIN_A) / {upper}_CURRENT_STEP_A;
    const float fc = (w - {upper}_VELOCITY_MIN_RAD_S) / {upper}_VELOCITY_STEP_RAD_S;
    if (!(fr >= 0.0f && fc >= 0.0f && fr <= (float)({upper}_N_CURRENT - 1) && fc <= (float)({upper}_N_VELOCITY - 1))) {{
        return {prefix}_plane(i, w);
    }}
    int r = (int)fr, c = (int)fc;
    if (r > {upper}_N_CURRENT - 2) r = {upper}_N_CURRENT - 2;
    if (c > {upper}_N_VELOCITY - 2) c = {upper}_N_VELOCITY - 2;
    const float tr = fr - (float)r, tc = fc - (float)c;
    const int16_t q00 = {upper}_DUTY[r][c], q01 = {upper}_DUTY[r][c + 1];
    const int16_t q10 = {upper}_DUTY[r + 1][c], q11 = {upper}_DUTY[r + 1][c + 1];
    if (q00 >= 0 && q01 >= 0 && q10 >= 0 && q11 >= 0) {{
        const float lower = (float)q00 + (float)(q01 - q00) * tc;
        const float upper = (float)q10 + (float)(q11 - q10) * tc;
        return (lower + (upper - lower) * tr) / (float){upper}_DUTY_SCALE;
    }}
    const int16_t nearest = {upper}_DUTY[r + (tr >= 0.5f)][c + (tc >= 0.5f)];
    if (nearest >= 0) return (float)nearest / (float){upper}_DUTY_SCALE;
    return {prefix}_plane(i, w);
}}

#endif /* {upper}_H */
"""
