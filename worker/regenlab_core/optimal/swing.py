"""Optimal regeneration in the prosthesis's swing, the dissertation's Appendix II.

Swing flexion and swing extension are separate problems on the swing model (5.4) with the drive
(5.1)–(5.2): the shank state (θ_S, θ̇_S) under a motor current i, with the thigh motion and
the knee joint's acceleration as exogenous inputs, minimising (5.23)/(5.25)

    J = σ1/2·(θ_K(T) − θ_K^goal)² + σ2/2·(θ̇_K(T) − θ̇_K^goal)² + ∫ R·i² + k·n(θ_K)·θ̇_K·i dt.

The Hamiltonian (5.24)/(5.26) H = P_E + p1·θ̇_S + p2·θ̈_S gives the co-states (5.27)–(5.28)
(from `knee_physics.swing_partials`, the one source of the dynamics and their partials; with
the exact Coulomb sign, since each phase keeps one direction of θ̇_K, (5.28)'s δ vanishes
inside it), the terminal conditions (5.29) and the
optimal current (5.30), chosen at every step among the positive, negative and zero candidates
(the β·|i| friction makes H piecewise quadratic in i).  The problem is solved by shooting on
p1(0), p2(0) until the sum of squared boundary errors is ≤ 1e-4, Table 5.4's weights by default.
The same integrator also runs the leg under a constant knee damping, the behaviour the optimum
must beat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares, minimize

from regenlab_schema import DeviceProfile

from .. import knee_physics as kp
from ..errors import ParameterError
from ..leg import STANDARD_GRAVITY_M_S2
from ..predict import RecordedSwing
from ..reference_gait import reference_stride
from .servo import ShootingError

__all__ = ["PHASES", "TABLE_5_4_WEIGHTS", "SwingPhaseProblem", "SwingPhaseSolution", "constant_damping_phase",
           "recorded_phases", "reference_phase", "solve_swing_phase", "transcribe_swing_phase"]

FloatArray = npt.NDArray[np.float64]

PHASES = ("swing_flexion", "swing_extension")
#: Table 5.4: (σ1 [J/rad²], σ2 [J·s²/rad²]) per phase
TABLE_5_4_WEIGHTS = {"swing_flexion": (400.0, 0.001), "swing_extension": (100.0, 0.1)}
TERMINAL_EXTENSION_SPEED_RAD_S = math.radians(80.0)  #: section 5.3.3: the terminal impact velocity goal, 80 °/s
SHOOTING_TOLERANCE = 1e-4  #: Appendix II: sum of squared boundary errors


@dataclass(frozen=True)
class SwingPhaseProblem:
    """One phase of swing: its exogenous inputs on a uniform grid from t = 0, the initial knee
    state, the kinematic goals at T and their weights (5.23)."""

    phase: str
    t_s: FloatArray
    thigh_angle_rad: FloatArray
    thigh_velocity_rad_s: FloatArray
    knee_accel_x_m_s2: FloatArray
    knee_accel_y_m_s2: FloatArray
    initial_knee_angle_rad: float
    initial_knee_velocity_rad_s: float
    knee_angle_goal_rad: float
    knee_velocity_goal_rad_s: float
    position_weight_j_per_rad2: float
    velocity_weight_j_s2_per_rad2: float
    walking_speed_m_s: float = float("nan")
    #: the knee motion the phase is set beside in Figs 5.4–5.5: the reference gait's, or the stride's as recorded
    nominal_knee_angle_rad: FloatArray | None = None
    nominal_knee_velocity_rad_s: FloatArray | None = None


def reference_phase(walking_speed_m_s: float, phase: str) -> SwingPhaseProblem:
    """A phase of the reference gait (`reference_gait`, 1 kHz) with section 5.3.3's goals: swing
    flexion from toe-off to the nominal peak, ending at the nominal peak angle at rest; swing
    extension from the nominal peak to heel strike, ending extended at −80 °/s; Table 5.4 weights."""
    if phase not in PHASES:
        raise ParameterError("phase", f"must be one of {', '.join(PHASES)}, got {phase!r}")
    ref = reference_stride(walking_speed_m_s)
    toe_off = ref.toe_off_index
    peak = toe_off + int(np.argmax(ref.knee_angle_rad[toe_off:]))
    window = slice(toe_off, peak + 1) if phase == "swing_flexion" else slice(peak, ref.t_s.shape[0])
    goal = (float(ref.knee_angle_rad[peak]), 0.0) if phase == "swing_flexion" else (0.0, -TERMINAL_EXTENSION_SPEED_RAD_S)
    weights = TABLE_5_4_WEIGHTS[phase]
    return SwingPhaseProblem(
        phase=phase, t_s=ref.t_s[window] - ref.t_s[window][0], thigh_angle_rad=ref.thigh_angle_rad[window],
        thigh_velocity_rad_s=ref.thigh_velocity_rad_s[window], knee_accel_x_m_s2=ref.knee_accel_x_m_s2[window],
        knee_accel_y_m_s2=ref.knee_accel_y_m_s2[window], initial_knee_angle_rad=float(ref.knee_angle_rad[window][0]),
        initial_knee_velocity_rad_s=0.0 if phase == "swing_extension" else float(ref.knee_velocity_rad_s[toe_off]),
        knee_angle_goal_rad=goal[0], knee_velocity_goal_rad_s=goal[1], position_weight_j_per_rad2=weights[0],
        velocity_weight_j_s2_per_rad2=weights[1], walking_speed_m_s=walking_speed_m_s,
        nominal_knee_angle_rad=ref.knee_angle_rad[window], nominal_knee_velocity_rad_s=ref.knee_velocity_rad_s[window])


def recorded_phases(swing: RecordedSwing) -> tuple[SwingPhaseProblem, SwingPhaseProblem]:
    """Swing flexion and swing extension of one recorded stride (a `predict.prediction_basis`
    swing): the exogenous inputs of (5.4), its own thigh motion, knee-joint acceleration and knee
    state, split at its recorded peak flexion; goals as `reference_phase`'s (section 5.3.3), the
    stride's own peak for swing flexion."""
    t = np.asarray(swing.inputs.t_s, dtype=np.float64)
    if t.shape[0] < 5 or not np.allclose(np.diff(t), t[1] - t[0], rtol=1e-3):
        raise ParameterError("t_s", f"stride {swing.index}: its swing needs a uniform grid of at least 5 samples")
    peak = int(np.argmax(swing.recorded_knee_angle_rad))
    if not 2 <= peak <= t.shape[0] - 3:
        raise ParameterError("knee_angle_rad", f"stride {swing.index}: its swing has no peak flexion inside it")
    speed = float(swing.inputs.walking_speed_m_s)

    def phase(name: str, window: slice, goal: tuple[float, float]) -> SwingPhaseProblem:
        weights = TABLE_5_4_WEIGHTS[name]
        return SwingPhaseProblem(
            phase=name, t_s=t[window] - t[window][0], thigh_angle_rad=np.asarray(swing.inputs.thigh_angle_rad)[window],
            thigh_velocity_rad_s=np.asarray(swing.inputs.thigh_velocity_rad_s)[window],
            knee_accel_x_m_s2=np.asarray(swing.inputs.knee_accel_x_m_s2)[window],
            knee_accel_y_m_s2=np.asarray(swing.inputs.knee_accel_y_m_s2)[window],
            initial_knee_angle_rad=float(swing.recorded_knee_angle_rad[window][0]),
            initial_knee_velocity_rad_s=float(swing.recorded_knee_velocity_rad_s[window][0]),
            knee_angle_goal_rad=goal[0], knee_velocity_goal_rad_s=goal[1], position_weight_j_per_rad2=weights[0],
            velocity_weight_j_s2_per_rad2=weights[1], walking_speed_m_s=speed,
            nominal_knee_angle_rad=np.asarray(swing.recorded_knee_angle_rad)[window],
            nominal_knee_velocity_rad_s=np.asarray(swing.recorded_knee_velocity_rad_s)[window])

    flexion = phase("swing_flexion", slice(0, peak + 1), (float(swing.recorded_knee_angle_rad[peak]), 0.0))
    extension = phase("swing_extension", slice(peak, t.shape[0]), (0.0, -TERMINAL_EXTENSION_SPEED_RAD_S))
    return flexion, extension


@numba.njit(cache=True, inline="always")
def _optimal_current(n: float, knee_vel: float, p2: float, drive: kp.DriveConstants, leg: kp.LegConstants) -> float:
    """i* of (5.30): the candidate of each assumed sign of i that is consistent with it, or zero,
    whichever makes H smallest (H − H(0) = R·i² + i·[n·k·θ̇_K − p2·(n·k − r·β·sgn i·sgn θ̇_K)/I])."""
    k, resistance = drive.torque_constant_nm_per_a, drive.winding_resistance_ohm
    r = kp.friction_reflection(n, drive.friction_reflection_r0, drive.friction_reflection_r1)
    sign_v = kp.smooth_sign(knee_vel, drive.sign_velocity_scale_rad_s)
    best_i, best_h = 0.0, 0.0
    for sign_i in (1.0, -1.0):
        slope = n * k * knee_vel - p2 * (n * k - r * drive.friction_current_sensitivity_nm_per_a * sign_i * sign_v) * \
            leg.inverse_inertia_per_kg_m2
        candidate = -slope / (2.0 * resistance)
        if candidate * sign_i > 0.0:
            h = resistance * candidate * candidate + slope * candidate
            if h < best_h:
                best_i, best_h = candidate, h
    return best_i


OPTIMAL, CONSTANT_DAMPING, PRESCRIBED_CURRENT = 0, 1, 2  #: what drives the motor in `_integrate`


@numba.njit(cache=True, inline="always")
def _rates(y: FloatArray, thigh: float, thigh_vel: float, ax: float, ay: float, mode: int, value: float,
           drive: kp.DriveConstants, leg: kp.LegConstants) -> tuple[float, float, float, float, float, float]:
    """(θ̇_S, θ̈_S, ṗ1, ṗ2, P_E) and i: under i* of (5.30) with (5.27)–(5.28), or under the current
    realising a constant knee damping `value`, or the current `value` (co-states then left at rest)."""
    knee = thigh - y[0]
    knee_vel = thigh_vel - y[1]
    n = kp.transmission_ratio(knee, drive.alpha0, drive.alpha1_per_rad, drive.alpha2_per_rad2)
    optimal = mode == OPTIMAL
    if optimal:
        current = _optimal_current(n, knee_vel, y[3], drive, leg)
    elif mode == CONSTANT_DAMPING:
        current = kp.current_for_knee_damping(n, knee_vel, value, drive.torque_constant_nm_per_a)
    else:
        current = value
    part = kp.swing_partials(y[0], y[1], current, thigh, thigh_vel, ax, ay, drive, leg)
    if not optimal:
        return y[1], part.shank_accel_rad_s2, 0.0, 0.0, part.electrical_power_w, current
    p1_rate = -part.d_power_d_shank_angle - y[3] * part.d_accel_d_shank_angle
    p2_rate = -part.d_power_d_shank_velocity - y[2] - y[3] * part.d_accel_d_shank_velocity
    return y[1], part.shank_accel_rad_s2, p1_rate, p2_rate, part.electrical_power_w, current


@numba.njit(cache=True)
def _integrate(state0: FloatArray, dt: float, thigh: FloatArray, thigh_vel: FloatArray, ax: FloatArray,
               ay: FloatArray, mode: int, values: FloatArray, drive: kp.DriveConstants,
               leg: kp.LegConstants) -> tuple[FloatArray, FloatArray, FloatArray]:
    """RK4 of (θ_S, θ̇_S, p1, p2) on the inputs' grid (inputs at the half step interpolated
    linearly; `values[j]`, the damping or current of `mode`, held over step j): the states, the
    current and P_E at every sample, and ∫P_E dt."""
    steps = thigh.shape[0]
    states = np.empty((steps, 4))
    currents = np.empty(steps)
    powers = np.empty(steps)
    y = state0.copy()
    energy = 0.0
    k = np.empty((4, 5))
    for j in range(steps):
        states[j] = y
        value = values[j]
        r = _rates(y, thigh[j], thigh_vel[j], ax[j], ay[j], mode, value, drive, leg)
        currents[j], powers[j] = r[5], r[4]
        if j == steps - 1:
            break
        half = (0.5 * (thigh[j] + thigh[j + 1]), 0.5 * (thigh_vel[j] + thigh_vel[j + 1]), 0.5 * (ax[j] + ax[j + 1]),
                0.5 * (ay[j] + ay[j + 1]))
        for m in range(5):
            k[0, m] = r[m]
        for stage in range(1, 4):
            weight = 0.5 if stage < 3 else 1.0
            trial = y + weight * dt * k[stage - 1, :4]
            if stage < 3:
                r2 = _rates(trial, half[0], half[1], half[2], half[3], mode, value, drive, leg)
            else:
                r2 = _rates(trial, thigh[j + 1], thigh_vel[j + 1], ax[j + 1], ay[j + 1], mode, value, drive, leg)
            for m in range(5):
                k[stage, m] = r2[m]
        y = y + dt / 6.0 * (k[0, :4] + 2.0 * k[1, :4] + 2.0 * k[2, :4] + k[3, :4])
        energy += dt / 6.0 * (k[0, 4] + 2.0 * k[1, 4] + 2.0 * k[2, 4] + k[3, 4])
    return states, np.append(currents, energy), powers


@dataclass(frozen=True)
class SwingPhaseSolution:
    """A phase integrated under i* (or a constant damping): the trajectory, the energy (5.15)
    [J, negative = regenerated], the cost (5.23) and, for the optimum, the shooting's outcome."""

    problem: SwingPhaseProblem
    knee_angle_rad: FloatArray
    knee_velocity_rad_s: FloatArray
    current_a: FloatArray
    knee_damping_nms_rad: FloatArray  #: −n·k·i/θ̇_K: the damping the current emulates at the knee
    electrical_power_w: FloatArray
    energy_j: float
    cost_j: float
    costates0: tuple[float, float] = (float("nan"), float("nan"))
    boundary_error: float = float("nan")  #: sum of squared errors of (5.29)
    iterations: int = 0

    def to_dict(self) -> dict[str, object]:
        """JSON form: the problem's goals and horizon, the trajectory and the figures."""
        p = self.problem
        damping = [float(v) if math.isfinite(v) else None for v in self.knee_damping_nms_rad]
        return {
            "phase": p.phase, "walking_speed_m_s": p.walking_speed_m_s, "horizon_s": float(p.t_s[-1]),
            "knee_angle_goal_rad": p.knee_angle_goal_rad, "knee_velocity_goal_rad_s": p.knee_velocity_goal_rad_s,
            "position_weight_j_per_rad2": p.position_weight_j_per_rad2, "velocity_weight_j_s2_per_rad2": p.velocity_weight_j_s2_per_rad2,
            "t_s": p.t_s.tolist(), "knee_angle_rad": self.knee_angle_rad.tolist(),
            "knee_velocity_rad_s": self.knee_velocity_rad_s.tolist(), "current_a": self.current_a.tolist(),
            "knee_damping_nms_rad": damping, "electrical_power_w": self.electrical_power_w.tolist(),
            "energy_j": self.energy_j, "cost_j": self.cost_j,
            "terminal_knee_angle_rad": float(self.knee_angle_rad[-1]),
            "terminal_knee_velocity_rad_s": float(self.knee_velocity_rad_s[-1]),
            "costates0": list(self.costates0), "boundary_error": self.boundary_error, "iterations": self.iterations,
        }


def _constants(device: DeviceProfile) -> tuple[kp.DriveConstants, kp.LegConstants]:
    """The exact sign of (5.1): each phase keeps one direction of θ̇_K (it is split where θ̇_K turns),
    so (5.28)'s δ vanishes inside it, which a smoothed sign would turn into a stiff co-state."""
    return kp.drive_constants(device.drive, 0.0), kp.leg_constants(device.leg, STANDARD_GRAVITY_M_S2)


def _run(problem: SwingPhaseProblem, device: DeviceProfile, costates: FloatArray, mode: int,
         values: FloatArray | float = 0.0) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    drive, leg = _constants(device)
    shank0 = problem.thigh_angle_rad[0] - problem.initial_knee_angle_rad
    shank_vel0 = problem.thigh_velocity_rad_s[0] - problem.initial_knee_velocity_rad_s
    state0 = np.array([shank0, shank_vel0, costates[0], costates[1]])
    dt = float(problem.t_s[1] - problem.t_s[0])
    schedule = np.broadcast_to(np.asarray(values, dtype=np.float64), problem.t_s.shape).copy()
    states, currents, powers = _integrate(state0, dt, problem.thigh_angle_rad, problem.thigh_velocity_rad_s,
                                          problem.knee_accel_x_m_s2, problem.knee_accel_y_m_s2, mode, schedule,
                                          drive, leg)
    return states, currents[:-1], powers, float(currents[-1])


def _terminal_errors(problem: SwingPhaseProblem, states: FloatArray) -> tuple[float, float, FloatArray]:
    """The knee's terminal errors and (5.29)'s residual p(T) − ∂Φ/∂(θ_S, θ̇_S)(T)."""
    angle_error = problem.thigh_angle_rad[-1] - states[-1, 0] - problem.knee_angle_goal_rad
    velocity_error = problem.thigh_velocity_rad_s[-1] - states[-1, 1] - problem.knee_velocity_goal_rad_s
    residual = np.array([states[-1, 2] + problem.position_weight_j_per_rad2 * angle_error,
                         states[-1, 3] + problem.velocity_weight_j_s2_per_rad2 * velocity_error])
    return angle_error, velocity_error, residual


def _solution(problem: SwingPhaseProblem, device: DeviceProfile, states: FloatArray, currents: FloatArray,
              powers: FloatArray, energy_j: float, **shooting: object) -> SwingPhaseSolution:
    knee = problem.thigh_angle_rad - states[:, 0]
    knee_vel = problem.thigh_velocity_rad_s - states[:, 1]
    n = (device.drive.transmission_alpha2_per_rad2 * knee + device.drive.transmission_alpha1_per_rad) * knee + \
        device.drive.transmission_alpha0
    with np.errstate(divide="ignore", invalid="ignore"):
        damping = np.where(np.abs(knee_vel) > 1e-6, -n * device.drive.torque_constant_nm_per_a * currents / knee_vel,
                           np.nan)
    angle_error, velocity_error, _ = _terminal_errors(problem, states)
    cost = energy_j + 0.5 * problem.position_weight_j_per_rad2 * angle_error**2 + 0.5 * problem.velocity_weight_j_s2_per_rad2 * velocity_error**2
    return SwingPhaseSolution(problem, knee, knee_vel, currents, damping, powers, energy_j, float(cost), **shooting)


def constant_damping_phase(problem: SwingPhaseProblem, device: DeviceProfile,
                           knee_damping_nms_rad: float) -> SwingPhaseSolution:
    """The phase under a constant knee damping B realised by the motor (i = −B·θ̇_K/(n·k), (5.1))."""
    states, currents, powers, energy = _run(problem, device, np.zeros(2), CONSTANT_DAMPING, knee_damping_nms_rad)
    return _solution(problem, device, states, currents, powers, energy)


def solve_swing_phase(problem: SwingPhaseProblem, device: DeviceProfile = DeviceProfile(),
                      tolerance: float = SHOOTING_TOLERANCE) -> SwingPhaseSolution:
    """The optimal current of one swing phase by shooting on p1(0), p2(0) (Appendix II): a
    least-squares search (scipy, trust-region) on the boundary errors of (5.29), started from
    p(0) = 0; raises ShootingError with the sum of squared errors when it stays above `tolerance`."""
    if problem.t_s.shape[0] < 3:
        raise ParameterError("t_s", "a phase needs at least three samples")
    scale = np.array([max(problem.position_weight_j_per_rad2, 1.0), 1.0 / device.leg.inertia_about_knee_kg_m2])

    def residual(x: FloatArray) -> FloatArray:
        states = _run(problem, device, x / scale, OPTIMAL)[0]
        return _terminal_errors(problem, states)[2]

    if not np.all(np.isfinite(residual(np.zeros(2)))):
        raise ShootingError(float("inf"), f"shooting cannot start on {problem.phase} at {problem.walking_speed_m_s:g} "
                            "m/s: the integration of (5.4) from p(0) = 0 is not finite (a gap or an overflow in the "
                            "phase's inputs); sum of squared errors inf")
    found = least_squares(residual, np.zeros(2), method="trf", x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                          max_nfev=200)
    costates = found.x / scale
    states, currents, powers, energy = _run(problem, device, costates, OPTIMAL)
    error = float(np.sum(_terminal_errors(problem, states)[2] ** 2))
    if not error <= tolerance:
        raise ShootingError(error, f"shooting did not meet the boundary conditions (5.29) of {problem.phase} at "
                            f"{problem.walking_speed_m_s:g} m/s: sum of squared errors {error:.3g} > {tolerance:g} "
                            f"after {found.nfev} integrations")
    return _solution(problem, device, states, currents, powers, energy, costates0=(float(costates[0]),
                     float(costates[1])), boundary_error=error, iterations=int(found.nfev))




def transcribe_swing_phase(problem: SwingPhaseProblem, device: DeviceProfile = DeviceProfile(),
                           segments: int = 40) -> SwingPhaseSolution:
    """The same problem by direct transcription, the independent cross-check of the shooting:
    the current piecewise constant on `segments` equal parts of the horizon, J of (5.23)
    minimised over those values by L-BFGS-B (scipy) from i = 0, each J the same RK4 integration
    of (5.4)/(5.1) under the prescribed current.  No co-state enters."""
    if not 1 <= segments <= problem.t_s.shape[0]:
        raise ParameterError("segments", f"must be in [1, {problem.t_s.shape[0]}], got {segments!r}")
    owner = np.minimum((np.arange(problem.t_s.shape[0]) * segments) // (problem.t_s.shape[0] - 1), segments - 1)

    def cost(values: FloatArray) -> float:
        states, currents, powers, energy = _run(problem, device, np.zeros(2), PRESCRIBED_CURRENT, values[owner])
        return _solution(problem, device, states, currents, powers, energy).cost_j

    found = minimize(cost, np.zeros(segments), method="L-BFGS-B", options={"maxiter": 2000, "maxfun": 200_000,
                                                                            "ftol": 1e-13, "gtol": 1e-9})
    states, currents, powers, energy = _run(problem, device, np.zeros(2), PRESCRIBED_CURRENT, found.x[owner])
    return _solution(problem, device, states, currents, powers, energy, iterations=int(found.nfev))
