"""Feedforward inversion of the averaged PWM model, dissertation section 3.3.2.1, (3.17)–(3.19).

The damping surface |z(u, ω)| of (3.15) is continuous and increases monotonically with the
duty cycle u, but it is piecewise, with a kink at the build-up threshold between the
discontinuous and continuous regimes (Fig 3.4).  It has no closed-form inverse, so u* with
z(u*, ω) = z_DES is found by Newton–Raphson on z(u) at fixed ω.  In magnitudes the step
(3.18) reads u_j = u_{j−1} − e_{j−1}/(∂|z|/∂u); the dissertation's "+" is the same step for its
z ≤ 0, whose slope is negative.

Derivative.  ∂z/∂u is a central difference of half-width h = 1e-6 (in duty cycle), with the
stencil shifted to [0, 2h] or [1 − 2h, 1] at the ends so that it never leaves [0, 1]:
(z(u + h) − z(u − h))/(2h).  At the threshold, where z is not differentiable, it equals the
mean of the two one-sided slopes, and within h of it a value between them, so it is defined
and positive everywhere (z increases strictly with u wherever current flows).  The analytic
derivative would save two model evaluations per step but needs separate formulas for both
regimes and an arbitrary choice at the kink; the finite difference is exact to about 1e-9
relative (round-off ≈ ε·z/h), far below the 0.1 % stopping tolerance.

Safeguard.  Every evaluation narrows a bracket [u_lo, u_hi] ⊂ [0, 1] around the root (z is
monotonic, so the sign of e tells the side).  The Newton step (3.18) is saturated to [0, 1]
at every iteration, as the dissertation does; if the saturated step falls outside the bracket
(possible where the slope changes abruptly at the kink), the bracket's midpoint is taken instead.
This keeps the method's one-or-two-step convergence near the root while ruling out cycling.
An unachievable target drives u to the bound (0 or 1) and the iteration stops there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError
from .averaged import SwitchingCircuit, operating_point_kernel

FloatArray = npt.NDArray[np.float64]

# Same floor as averaged.py: ω = 0 has no damping quotient.
_OMEGA_FLOOR_RAD_S = 1e-6
# Half-width of the central difference for ∂z/∂u (duty cycle units).
_DERIVATIVE_STEP = 1e-6


@numba.njit(cache=True, inline="always")
def _damping_at(u: float, speed: float, k: float, inductance_h: float, r_p: float, r_r: float,
                clamp_v: float, period_s: float) -> float:
    """|z(u, ω)| = k·i_AVG/ω of (3.15) for one point, ω already floored."""
    current = operating_point_kernel(u, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)[0]
    return k * current / speed


@numba.njit(cache=True)
def damping_slope_kernel(u: float, omega_rad_s: float, k: float, inductance_h: float, r_p: float,
                         r_r: float, clamp_v: float, period_s: float) -> float:
    """∂|z|/∂u at (u, ω) [N·m·s/rad per unit duty], the derivative used in (3.18).

    Central difference of half-width 1e-6 whose stencil is shifted to stay inside [0, 1];
    at the continuous/discontinuous threshold it is the mean of the one-sided slopes.
    """
    speed = max(abs(omega_rad_s), _OMEGA_FLOOR_RAD_S)
    low = min(max(u - _DERIVATIVE_STEP, 0.0), 1.0 - 2.0 * _DERIVATIVE_STEP)
    high = low + 2.0 * _DERIVATIVE_STEP
    z_high = _damping_at(high, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
    z_low = _damping_at(low, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
    return (z_high - z_low) / (high - low)


@numba.njit(cache=True)
def invert_kernel(target_damping_nms_rad: float, omega_rad_s: float, k: float, inductance_h: float,
                  r_p: float, r_r: float, clamp_v: float, period_s: float, u_start: float,
                  rel_tol: float, max_iterations: int) -> tuple[float, int, bool]:
    """(u, iterations, achievable): Newton–Raphson (3.17)–(3.19) on |z(u, ω)| (magnitudes, ω ≥ 0).

    e_{j−1} = z(u_{j−1}, ω) − z_DES (3.17); u_j = sat[0,1](u_{j−1} − e_{j−1}/(∂z/∂u)) (3.18),
    replaced by the bracket midpoint when it leaves the bracket of the root; stop when
    e_%j = |z(u_j, ω) − z_DES|/z_DES ≤ rel_tol (3.19) or after `max_iterations` steps (M), or
    when u sits at a bound that the error pushes beyond (the target is out of reach).
    `u_start` is the warm start (the previous call's result; 0.5 at startup).  ω is floored
    at 1e-6 rad/s as in averaged.py.  `iterations` counts Newton updates (0 if u_start
    already meets the tolerance).  `achievable` is z(0, ω)·(1 − rel_tol) ≤ z_DES ≤
    z(1, ω)·(1 + rel_tol).  A target ≤ 0 returns u = 0, achievable only below ω_MAX (3.16).
    """
    speed = max(abs(omega_rad_s), _OMEGA_FLOOR_RAD_S)
    target = target_damping_nms_rad
    if not target > 0.0:  # also catches NaN
        z_open = _damping_at(0.0, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
        return 0.0, 0, z_open <= 0.0
    u = min(max(u_start, 0.0), 1.0)
    u_lo, u_hi = 0.0, 1.0
    z = _damping_at(u, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
    iterations = 0
    while abs(z - target) > rel_tol * target and iterations < max_iterations:
        error = z - target  # (3.17)
        if error > 0.0:
            u_hi = u
            if u <= 0.0:
                break  # z(0, ω) > z_DES: above ω_MAX, out of reach
        else:
            u_lo = u
            if u >= 1.0:
                break  # z(1, ω) < z_DES: beyond the short-circuit damping
        slope = damping_slope_kernel(u, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
        candidate = u - error / slope if slope > 0.0 else -1.0  # (3.18)
        candidate = min(max(candidate, 0.0), 1.0)
        if not (u_lo <= candidate <= u_hi) or candidate == u:
            candidate = 0.5 * (u_lo + u_hi)
        u = candidate
        z = _damping_at(u, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
        iterations += 1
    if abs(z - target) <= rel_tol * target:  # (3.19)
        return u, iterations, True
    z_open = _damping_at(0.0, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
    z_short = _damping_at(1.0, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
    achievable = z_open * (1.0 - rel_tol) <= target <= z_short * (1.0 + rel_tol)
    return u, iterations, achievable



@numba.njit(cache=True)
def _invert_arrays(
    target: FloatArray, omega: FloatArray, k: float, inductance_h: float, r_p: float, r_r: float,
    clamp_v: float, period_s: float, u_start: float, rel_tol: float, max_iterations: int, chained: bool,
    u_out: FloatArray, iterations_out: npt.NDArray[np.int64], achievable_out: npt.NDArray[np.bool_],
    error_out: FloatArray,
) -> None:
    u_previous = u_start
    for index in range(target.size):
        start = u_previous if chained else u_start
        u, iterations, achievable = invert_kernel(target[index], omega[index], k, inductance_h, r_p, r_r,
                                                  clamp_v, period_s, start, rel_tol, max_iterations)
        speed = max(abs(omega[index]), _OMEGA_FLOOR_RAD_S)
        z = _damping_at(u, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
        if target[index] > 0.0:
            error_out[index] = abs(z - target[index]) / target[index]
        else:
            error_out[index] = 0.0 if z <= 0.0 else math.inf
        u_out[index] = u
        iterations_out[index] = iterations
        achievable_out[index] = achievable
        u_previous = u


@numba.njit(cache=True)
def _bisect_arrays(
    target: FloatArray, omega: FloatArray, k: float, inductance_h: float, r_p: float, r_r: float,
    clamp_v: float, period_s: float, tol: float, out: FloatArray,
) -> None:
    for index in range(target.size):
        speed = max(abs(omega[index]), _OMEGA_FLOOR_RAD_S)
        low, high = 0.0, 1.0
        if _damping_at(1.0, speed, k, inductance_h, r_p, r_r, clamp_v, period_s) <= target[index]:
            low = 1.0
        elif _damping_at(0.0, speed, k, inductance_h, r_p, r_r, clamp_v, period_s) >= target[index]:
            high = 0.0
        while high - low > tol:
            middle = 0.5 * (low + high)
            if _damping_at(middle, speed, k, inductance_h, r_p, r_r, clamp_v, period_s) < target[index]:
                low = middle
            else:
                high = middle
        out[index] = 0.5 * (low + high)


@dataclass(frozen=True)
class InversionResult:
    """Feedforward duty cycles for arrays of targets (all arrays share the broadcast shape).

    `u` is u_FF in [0, 1]; `achievable` says z(0, ω) ≤ z_DES ≤ z(1, ω) (within rel_tol);
    `iterations` the Newton updates (3.18) used; `final_rel_error` e_% of (3.19) at u.
    """

    u: FloatArray
    achievable: npt.NDArray[np.bool_]
    iterations: npt.NDArray[np.int64]
    final_rel_error: FloatArray


def _checked_settings(rel_tol: float, max_iterations: int, u_start: float) -> None:
    if not 0.0 < rel_tol < 1.0:
        raise ParameterError("rel_tol", "relative tolerance must be within (0, 1)")
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ParameterError("max_iterations", "iteration limit M must be an integer ≥ 1")
    if not 0.0 <= u_start <= 1.0:
        raise ParameterError("u_start", "initial duty cycle must be within [0, 1]")


def _checked_targets(target: npt.ArrayLike, omega: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    damping = np.asarray(target, dtype=np.float64)
    speed = np.asarray(omega, dtype=np.float64)
    if not np.all(np.isfinite(damping)) or np.any(damping < 0.0):
        raise ParameterError("target_damping_nms_rad", "desired damping magnitude must be finite and ≥ 0")
    if not np.all(np.isfinite(speed)):
        raise ParameterError("omega_rad_s", "motor speed must be finite")
    return np.broadcast_arrays(damping, speed)


def invert_damping(
    target_damping_nms_rad: npt.ArrayLike, omega_rad_s: npt.ArrayLike, params: PwmDriveParams, *,
    u_start: float = 0.5, rel_tol: float = 1e-3, max_iterations: int = 5, chained: bool = False,
) -> InversionResult:
    """Feedforward duty cycles u_FF with |z(u_FF, ω)| ≈ z_DES, Newton–Raphson (3.17)–(3.19).

    Targets [N·m·s/rad] and motor speeds [rad/s] broadcast.  Each element starts from
    `u_start`, or, with `chained=True`, from the previous element's result (the elements are
    then successive control-loop calls, as in section 3.3.2.1's warm start).  Defaults are
    the dissertation's: 0.1 % relative tolerance, M = 5, u_0 = 0.5.
    """
    _checked_settings(rel_tol, max_iterations, u_start)
    damping, speed = _checked_targets(target_damping_nms_rad, omega_rad_s)
    shape = damping.shape
    flat_z = np.ascontiguousarray(damping).ravel()
    flat_w = np.ascontiguousarray(speed).ravel()
    u, error = np.empty(flat_z.size), np.empty(flat_z.size)
    iterations = np.empty(flat_z.size, dtype=np.int64)
    achievable = np.empty(flat_z.size, dtype=np.bool_)
    k, inductance, r_p, r_r, clamp_v, _supply_v, period = SwitchingCircuit.from_params(params).as_tuple()
    _invert_arrays(flat_z, flat_w, k, inductance, r_p, r_r, clamp_v, period, float(u_start), float(rel_tol),
                   int(max_iterations), chained, u, iterations, achievable, error)
    return InversionResult(u.reshape(shape), achievable.reshape(shape), iterations.reshape(shape),
                           error.reshape(shape))


def reference_inverse(
    target_damping_nms_rad: npt.ArrayLike, omega_rad_s: npt.ArrayLike, params: PwmDriveParams, *,
    tol: float = 1e-12,
) -> FloatArray:
    """The exact inverse u* of (3.15) by bisection on the monotonic z(u, ω), to `tol` in u.

    A reference for the Newton iteration (3.17)–(3.19) and for tables; unreachable targets
    give the saturated duty (1 above z(1, ω), 0 below z(0, ω)).
    """
    if not 0.0 < tol < 1.0:
        raise ParameterError("tol", "bisection tolerance must be within (0, 1)")
    damping, speed = _checked_targets(target_damping_nms_rad, omega_rad_s)
    flat_z = np.ascontiguousarray(damping).ravel()
    flat_w = np.ascontiguousarray(speed).ravel()
    out = np.empty(flat_z.size)
    k, inductance, r_p, r_r, clamp_v, _supply_v, period = SwitchingCircuit.from_params(params).as_tuple()
    _bisect_arrays(flat_z, flat_w, k, inductance, r_p, r_r, clamp_v, period, float(tol), out)
    return out.reshape(damping.shape)


class FeedforwardInverter:
    """The firmware-style feedforward of section 3.3.2.1: one Newton call (3.17)–(3.19) per
    control-loop iteration, warm-started from the previous call's duty cycle (0.5 at start).

    After each `update`, `u`, `iterations` and `achievable` describe the last call.
    """

    def __init__(self, params: PwmDriveParams, *, rel_tol: float = 1e-3, max_iterations: int = 5,
                 u_start: float = 0.5) -> None:
        _checked_settings(rel_tol, max_iterations, u_start)
        self._circuit = SwitchingCircuit.from_params(params).as_tuple()
        self.rel_tol = float(rel_tol)
        self.max_iterations = int(max_iterations)
        self.u = float(u_start)
        self.iterations = 0
        self.achievable = True

    def update(self, target_damping_nms_rad: float, omega_rad_s: float) -> float:
        """u_FF for desired damping magnitude [N·m·s/rad] at motor speed [rad/s], (3.17)–(3.19)."""
        k, inductance, r_p, r_r, clamp_v, _supply_v, period = self._circuit
        self.u, self.iterations, self.achievable = invert_kernel(
            target_damping_nms_rad, omega_rad_s, k, inductance, r_p, r_r, clamp_v, period,
            self.u, self.rel_tol, self.max_iterations)
        return self.u

    def reset(self, u_start: float = 0.5) -> None:
        """Forget the warm start: the next call starts from `u_start` (startup: 0.5)."""
        _checked_settings(self.rel_tol, self.max_iterations, u_start)
        self.u = float(u_start)
