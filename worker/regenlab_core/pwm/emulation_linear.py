"""Linear stability of damping emulation: conventional (4.10) root locus over B, passive (4.13).

State of the conventional closed loop, in this order (4.10):

    x = [q̇, q̂, e_I, i_M]                      (rad/s, rad/s, A·s, A)
    ẋ = A(B)·x + b·τ_E,   b = [1/I_0, 0, 0, 0]ᵀ

with K = k·n in place of the dissertation's k (gearhead, see `damping_emulation`).  When the
controller has digital-loop delays, each adds one first-order Padé state after i_M:
z_ref (delayed q̂ = 2·z_ref − q̂, rad/s) and z_duty (applied duty = 2·z_duty − u, [1]).
A(B) is affine in B, A(B) = A_0 + B·A_1, which makes the root locus one batched
eigenvalue call over an array of B.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError
from .damping_emulation import (
    DampingRig,
    EmulationController,
    output_torque_constant_nm_per_a,
)

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

STATE_NAMES_410 = ("velocity_rad_s", "filtered_velocity_rad_s", "error_integral_a_s", "motor_current_a")
_REFERENCE_STATE = "reference_delay_state_rad_s"
_DUTY_STATE = "duty_delay_state"


def conventional_state_names(controller: EmulationController) -> tuple[str, ...]:
    """Names of the conventional closed-loop states, (4.10) plus one per non-zero Padé delay."""
    names: tuple[str, ...] = STATE_NAMES_410
    if controller.reference_delay_s > 0:
        names += (_REFERENCE_STATE,)
    if controller.duty_delay_s > 0:
        names += (_DUTY_STATE,)
    return names


def _conventional_matrix(
    damping_nms_rad: float, drive: PwmDriveParams, rig: DampingRig, controller: EmulationController
) -> FloatArray:
    """A(B) for one B, written row by row from (4.1)–(4.4), (4.7), (4.8) and the Padé delays.

    Each local is the row vector that maps the state to that signal.
    """
    names = conventional_state_names(controller)
    unit = dict(zip(names, np.eye(len(names))))
    velocity, filtered, integral, current = (unit[name] for name in STATE_NAMES_410)
    gain_k = output_torque_constant_nm_per_a(drive)
    ref_delay, duty_delay = controller.reference_delay_s, controller.duty_delay_s
    delayed_velocity = 2.0 * unit[_REFERENCE_STATE] - filtered if ref_delay > 0 else filtered
    error = -damping_nms_rad / gain_k * delayed_velocity - current  # (4.2), i_REF = -B q̂ / K
    command = controller.proportional_gain_per_a * error + controller.integral_gain_per_a_s * integral  # (4.4)
    applied_duty = 2.0 * unit[_DUTY_STATE] - command if duty_delay > 0 else command
    voltage = drive.supply_voltage_v * applied_duty  # v_M = u v_E
    rows = [
        (-rig.damping_nms_rad * velocity + gain_k * current) / rig.inertia_kg_m2,  # (4.7)
        (velocity - filtered) / controller.velocity_filter_time_constant_s,  # first-order filter T_F
        error,  # (4.3)
        (voltage - drive.winding_resistance_ohm * current - gain_k * velocity) / drive.inductance_h,  # (4.1)
    ]
    if ref_delay > 0:
        rows.append(2.0 / ref_delay * (filtered - unit[_REFERENCE_STATE]))
    if duty_delay > 0:
        rows.append(2.0 / duty_delay * (command - unit[_DUTY_STATE]))
    return np.vstack(rows)


def conventional_state_matrix(
    damping_nms_rad: npt.ArrayLike, drive: PwmDriveParams, rig: DampingRig, controller: EmulationController
) -> FloatArray:
    """State matrix A(B) of conventional damping emulation, dissertation (4.10), at the output.

    damping_nms_rad [N·m·s/rad], scalar or array of shape (m,)  ->  (n, n) or (m, n, n),
    n = 4 without delays (exactly (4.10) with k → k·n), up to 6 with the Padé delay states.
    """
    damping = np.asarray(damping_nms_rad, dtype=np.float64)
    if np.any(~np.isfinite(damping)) or np.any(damping < 0):
        raise ParameterError("damping_nms_rad", "must be finite and in [0, inf)")
    base = _conventional_matrix(0.0, drive, rig, controller)
    slope = _conventional_matrix(1.0, drive, rig, controller) - base
    return base + damping[..., None, None] * slope


def conventional_input_matrix(rig: DampingRig, controller: EmulationController) -> FloatArray:
    """Input vector b of (4.10) for τ_E [N·m] -> state derivative, shape (n, 1)."""
    column = np.zeros((len(conventional_state_names(controller)), 1))
    column[0, 0] = 1.0 / rig.inertia_kg_m2
    return column


def conventional_eigenvalues(
    damping_nms_rad: npt.ArrayLike, drive: PwmDriveParams, rig: DampingRig, controller: EmulationController
) -> ComplexArray:
    """Closed-loop poles of (4.10) at each B [1/s], shape (n,) or (m, n), sorted by real part."""
    poles = np.linalg.eigvals(conventional_state_matrix(damping_nms_rad, drive, rig, controller))
    return np.take_along_axis(poles, np.argsort(poles.real, axis=-1), axis=-1).astype(np.complex128)


@dataclass(frozen=True)
class RootLocus:
    """Poles of (4.10) over a sweep of B (Fig 4.3).

    damping_nms_rad (m,) [N·m·s/rad]; poles (m, n) [1/s], each row sorted by real part;
    max_real_part_per_s (m,) [1/s], positive where the loop is unstable.
    """

    damping_nms_rad: FloatArray
    poles: ComplexArray
    max_real_part_per_s: FloatArray

    def to_dict(self) -> dict[str, list[float] | list[list[float]]]:
        """Plain lists for plotting: B, pole real and imaginary parts, max real part."""
        return {
            "damping_nms_rad": self.damping_nms_rad.tolist(),
            "pole_real_per_s": self.poles.real.tolist(),
            "pole_imag_rad_s": self.poles.imag.tolist(),
            "max_real_part_per_s": self.max_real_part_per_s.tolist(),
        }


def root_locus(
    damping_nms_rad: npt.ArrayLike, drive: PwmDriveParams, rig: DampingRig, controller: EmulationController
) -> RootLocus:
    """Root locus of conventional damping emulation (4.10) over an array of B, Fig 4.3."""
    damping = np.atleast_1d(np.asarray(damping_nms_rad, dtype=np.float64))
    poles = conventional_eigenvalues(damping, drive, rig, controller)
    return RootLocus(damping, poles, poles.real.max(axis=-1))


def default_damping_grid(drive: PwmDriveParams, points: int = 400) -> FloatArray:
    """Sweep for the stability search: 0 to 10·B_MAX (section 4.6), `points` samples."""
    return np.linspace(0.0, 10.0 * drive.output_winding_short_circuit_damping_nms_rad, points)


def stability_limit(
    drive: PwmDriveParams,
    rig: DampingRig,
    controller: EmulationController,
    damping_grid_nms_rad: npt.ArrayLike | None = None,
) -> float:
    """B_crit of conventional damping emulation (4.10), section 4.3.2 / Fig 4.3 [N·m·s/rad].

    The first B on the (increasing) grid where the largest pole real part turns positive
    brackets the crossing, refined with brentq on max Re λ(B).  Returns ``inf`` when the loop
    is stable over the whole grid and the first grid value when it is already unstable there.
    """
    if damping_grid_nms_rad is None:
        grid = default_damping_grid(drive)
    else:
        grid = np.asarray(damping_grid_nms_rad, dtype=np.float64)
    if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0):
        raise ParameterError("damping_grid_nms_rad", "must be a strictly increasing 1-D array of at least 2 values")
    locus = root_locus(grid, drive, rig, controller)
    unstable = np.flatnonzero(locus.max_real_part_per_s > 0)
    if unstable.size == 0:
        return math.inf
    if unstable[0] == 0:
        return float(grid[0])

    def max_real(damping: float) -> float:
        return float(conventional_eigenvalues(damping, drive, rig, controller).real.max())

    return float(brentq(max_real, grid[unstable[0] - 1], grid[unstable[0]], xtol=1e-9, rtol=1e-10))


def passive_linear_matrix(drive: PwmDriveParams, rig: DampingRig, controller: EmulationController) -> FloatArray:
    """Linear part A of passive damping emulation, dissertation (4.13), states [q̇, q̂, i_M].

    Independent of B: the damping command only enters through the bounded duty sat(u, 0, 1)
    in the nonlinear term g = −(K/L)·sat(u, 0, 1)·q̇ (Lyapunov–Malkin argument, section 4.3.2).
    """
    gain_k = output_torque_constant_nm_per_a(drive)
    filter_rate = 1.0 / controller.velocity_filter_time_constant_s
    return np.array(
        [
            [-rig.damping_nms_rad / rig.inertia_kg_m2, 0.0, gain_k / rig.inertia_kg_m2],
            [filter_rate, -filter_rate, 0.0],
            [0.0, 0.0, -drive.winding_resistance_ohm / drive.inductance_h],
        ]
    )


def passive_linear_eigenvalues(drive: PwmDriveParams, rig: DampingRig, controller: EmulationController) -> ComplexArray:
    """Eigenvalues of A in (4.13) [1/s], sorted by real part: −B_0/I_0, −1/T_F, −R/L."""
    poles = np.linalg.eigvals(passive_linear_matrix(drive, rig, controller))
    return poles[np.argsort(poles.real)].astype(np.complex128)
