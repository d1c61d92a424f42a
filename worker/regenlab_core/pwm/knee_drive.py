"""The passive PWM drive on the knee: commanded damping -> duty cycle -> realised torque and
power into the supply, for the swing simulator (dissertation chapters 3 and 5).

The ECT motor is braked by PWM shorting of its leads into the battery (section 5.2, [12]).
At every controller sample the swing simulator hands the saturated knee damping command b of
its law (5.7)-(5.9) to `feedforward_sample`: it becomes the motor-side damping
z_DES = b/n(θ_K)² (transmission (5.2)), and the feedforward duty cycle u is the Newton-Raphson
inverse (3.17)-(3.19) of the averaged model |z(u, ω)| (3.15) at the motor speed
|ω_M| = |n(θ_K)·θ̇_K|, warm-started from the previous sample's u, with e_% = 0.1 % and M = 5.
u is held until the next sample (zero-order hold, as firmware does) and `held_current` gives
the average current (3.11)/(3.12) that it produces at any motor speed in between: the motor
term of (5.1) is n·k·i with i = −sgn(θ̇_K)·|i_AVG|, which equals −n²·z·θ̇_K.

The motor (k, R_W) is the device's and must be the PWM set's (`actuator.EctLowGearDrive`
refuses another); the set adds the winding inductance L, the bridge and the supply (R_ON, v_D,
R_D, R_E, v_E, T_PWM); the transmission n(θ_K) and the drive friction of (5.1) are the device
profile's.  The set's `gear_ratio` (a gearhead on the Table 4.1 rig) is not used:
on the knee the motor-to-joint ratio is n(θ_K).

Power into the supply is (3.24), v_E·(charge into the supply per period)/T_PWM; its energy
E_supply = −∫P dt is negative when regenerating, the sign of (5.3).  The losses
E_supply − E_E ≥ 0 against the electrical energy (5.3) of the average current are those of
switching the current through the bridge: R_ON, the diodes (v_D, R_D), R_E and the winding's
extra R_W·(mean i² − i_AVG²) of the current ripple.  The averaged model has no
switching-transition losses of the MOSFETs themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError
from .averaged import _OMEGA_FLOOR_RAD_S, SwitchingCircuit, operating_point_kernel
from .inversion import invert_kernel

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

FEEDFORWARD_REL_TOL = 1e-3  # e_% of (3.19)
FEEDFORWARD_MAX_ITERATIONS = 5  # M of (3.19)
DUTY_AT_START = 0.5  # the first sample's warm start

# The kernel's parameter array: SwitchingCircuit.as_tuple() order, then the feedforward settings.
_K, _L, _R_P, _R_R, _CLAMP, _V_E, _T, _TOL, _MAX_IT = range(9)
# Rows of the float sample records and of the integer sample codes.
DUTY, AVG_CURRENT, COMMANDED_DAMPING, DAMPING, SUPPLY_POWER = range(5)
N_RECORDS = 5
REGIME, ITERATIONS, ACHIEVABLE = range(3)
N_CODES = 3


def circuit_array(
    params: PwmDriveParams,
    rel_tol: float = FEEDFORWARD_REL_TOL,
    max_iterations: int = FEEDFORWARD_MAX_ITERATIONS,
) -> FloatArray:
    """Table 3.1's circuit constants (k, L, R_W + 2R_ON, R_W + 2R_D + R_E, v_E + 2v_D, v_E, T_PWM)
    and the feedforward's e_% and M of (3.19), packed for the compiled kernels."""
    if not 0.0 < rel_tol < 1.0:
        raise ParameterError("rel_tol", "the feedforward tolerance e_% must lie in (0, 1)")
    if not 1 <= max_iterations <= 100:
        raise ParameterError("max_iterations", "the feedforward needs 1 to 100 iterations M")
    return np.array([*SwitchingCircuit.from_params(params).as_tuple(), rel_tol, float(max_iterations)])


@numba.njit(cache=True, inline="always")
def _operating_point(u: float, motor_velocity_rad_s: float, c: FloatArray) -> tuple[float, float, float, int]:
    """(|i_AVG|, |z|, P into the supply, regime) at duty u: (3.11)/(3.12), (3.15), (3.24); speed
    floored as in averaged.py."""
    speed = max(abs(motor_velocity_rad_s), _OMEGA_FLOOR_RAD_S)
    current, charge_r, _t_n, regime = operating_point_kernel(
        u, speed, c[_K], c[_L], c[_R_P], c[_R_R], c[_CLAMP], c[_T])
    return current, c[_K] * current / speed, c[_V_E] * charge_r / c[_T], regime


@numba.njit(cache=True, inline="always")
def _opposing(magnitude_a: float, motor_velocity_rad_s: float) -> float:
    """The signed current i = −sgn(ω_M)·|i_AVG|: passive braking always opposes motion (z ≤ 0)."""
    if motor_velocity_rad_s > 0.0:
        return -magnitude_a
    if motor_velocity_rad_s < 0.0:
        return magnitude_a
    return 0.0


@numba.njit(cache=True, inline="always")
def held_current(u: float, motor_velocity_rad_s: float, c: FloatArray) -> float:  # pragma: no cover - compiled
    """Signed average motor current [A] at a held duty cycle u and motor speed ω_M = n·θ̇_K
    [rad/s]: −sgn(ω_M)·|i_AVG(u, |ω_M|)| of (3.11)/(3.12)."""
    return _opposing(_operating_point(u, motor_velocity_rad_s, c)[0], motor_velocity_rad_s)


@numba.njit(cache=True, inline="always")
def feedforward_sample(
    motor_damping_nms_rad: float, motor_velocity_rad_s: float, u_previous: float, c: FloatArray,
    records: FloatArray, codes: npt.NDArray[np.int8], i: int, j: int,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """One controller sample: u = Newton-Raphson inverse (3.17)-(3.19) of z_DES at |ω_M| warm-started
    at `u_previous`, then the operating point it realises there.  Writes records[:, i, j] (DUTY,
    AVG_CURRENT, COMMANDED_DAMPING, DAMPING, SUPPLY_POWER) and codes[:, i, j] (REGIME, ITERATIONS,
    ACHIEVABLE); returns (u, signed current [A], realised motor damping |z| [N·m·s/rad]).

    A previous duty of 0 (leads open, e.g. before the (5.9) extension onset) says nothing about
    the next command, and Newton's slope is nearly flat there, so the search restarts from the
    dissertation's start-up guess u0 = 0.5 (section 3.3.2.1) instead."""
    u_start = u_previous if u_previous > 0.0 else 0.5
    u, iterations, achievable = invert_kernel(
        motor_damping_nms_rad, motor_velocity_rad_s, c[_K], c[_L], c[_R_P], c[_R_R], c[_CLAMP], c[_T],
        u_start, c[_TOL], int(c[_MAX_IT]))
    magnitude, z, power, regime = _operating_point(u, motor_velocity_rad_s, c)
    records[DUTY, i, j], records[AVG_CURRENT, i, j] = u, magnitude
    records[COMMANDED_DAMPING, i, j], records[DAMPING, i, j], records[SUPPLY_POWER, i, j] = motor_damping_nms_rad, z, power
    codes[REGIME, i, j], codes[ITERATIONS, i, j], codes[ACHIEVABLE, i, j] = regime, iterations, achievable
    return u, _opposing(magnitude, motor_velocity_rad_s), z


@dataclass(frozen=True)
class SupplyEnergy:
    """Energy delivered into the supply, E_supply = −∫P dt with P of (3.24) [J] (negative =
    regeneration, the sign of (5.3)), and the losses E_supply − E_E ≥ 0 [J] against the
    electrical energy (5.3) of the average current; arrays over sets."""

    supply_j: FloatArray
    losses_j: FloatArray


@dataclass(frozen=True)
class PwmSwingRecord:
    """What the PWM drive did at each sample (n_sets, n_steps) and per set (n_sets,).

    `commanded_motor_damping_nms_rad` is z_DES = b/n² of the saturated knee command,
    `motor_damping_nms_rad` the realised |z(u, |ω_M|)| (3.15), `supply_power_w` P of (3.24)
    (≥ 0, into the supply), `regime` the `averaged.Regime` codes, `achievable` the inversion's
    verdict (False beyond the passive limits z(0, ω) ≤ z ≤ z(1, ω)), `n_unachievable` its count.
    """

    drive: PwmDriveParams
    duty: FloatArray
    avg_current_a: FloatArray
    commanded_motor_damping_nms_rad: FloatArray
    motor_damping_nms_rad: FloatArray
    supply_power_w: FloatArray
    regime: npt.NDArray[np.int8]
    feedforward_iterations: npt.NDArray[np.int8]
    achievable: BoolArray
    n_unachievable: IntArray
    swing_flexion: SupplyEnergy
    swing_extension: SupplyEnergy
    swing: SupplyEnergy  # sum of the two phases


def sample_arrays(shape: tuple[int, int]) -> tuple[FloatArray, npt.NDArray[np.int8]]:
    """Records and codes of the feedforward (3.17)-(3.19) for a kernel run with the PWM drive over
    (n_sets, n_steps) samples."""
    return np.empty((N_RECORDS, *shape)), np.empty((N_CODES, *shape), dtype=np.int8)


def swing_record(
    params: PwmDriveParams, records: FloatArray, codes: npt.NDArray[np.int8], supply_j: FloatArray,
    electrical_j: FloatArray,
) -> PwmSwingRecord:
    """The record of one kernel run; `supply_j` ((3.24)) and `electrical_j` ((5.3)) are (phase, set) energies [J]
    (swing flexion, swing extension) by the trapezoid rule of `energy.power_integrals`."""
    phases = [SupplyEnergy(supply_j[k], supply_j[k] - electrical_j[k]) for k in range(2)]
    total = supply_j[0] + supply_j[1]
    achievable = codes[ACHIEVABLE].astype(bool)
    return PwmSwingRecord(
        drive=params,
        duty=records[DUTY],
        avg_current_a=records[AVG_CURRENT],
        commanded_motor_damping_nms_rad=records[COMMANDED_DAMPING],
        motor_damping_nms_rad=records[DAMPING],
        supply_power_w=records[SUPPLY_POWER],
        regime=codes[REGIME],
        feedforward_iterations=codes[ITERATIONS],
        achievable=achievable,
        n_unachievable=(~achievable).sum(axis=1),
        swing_flexion=phases[0],
        swing_extension=phases[1],
        swing=SupplyEnergy(total, total - (electrical_j[0] + electrical_j[1])),
    )
