"""The u-inversion (W13)–(W17) of a whole population reduced to what BBO's cost (W18) needs, compiled.

`invert` (numpy) keeps every trajectory of a batch; BBO needs per design only Δq_C from (W16), max |u|
and which of section IV's constraints fails.  This kernel computes exactly those in one pass over the
stride per design, the same expressions in the same order as `kinematics.motor_motion`, `models` and
`inversion.invert` (the tests hold it to them to 1e-9), with no (designs × stride) arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from .kinematics import DEAD_CENTRE_SIN

FloatArray = npt.NDArray[np.float64]

FEASIBLE, BAD_GEOMETRY, UNREAL_U, U_ABOVE_ONE = 0, 1, 2, 3
MODEL_CODES = {"basic": 0, "coulomb": 1, "efficiency": 2}


@numba.njit(cache=True)
def population_charge_kernel(x: FloatArray, knee: FloatArray, velocity: FloatArray, accel: FloatArray,
                             moment: FloatArray, step_s: float, motor: FloatArray, model_code: int,
                             force_driven_efficiency: float, extension_nm: FloatArray, retraction_nm: FloatArray
                             ) -> tuple[FloatArray, FloatArray, npt.NDArray[np.int64]]:
    """Per row of x (C, K, a, d, γ, ϕ_l, l [mm/rev], q_C0): Δq_C of (W16), max |u| and the status
    (0 feasible, 1 b or G of (W1)–(W3) not real, 2 u not real, 3 |u| > 1).  motor = (α, R, J_m, m, c)."""
    alpha, res, jm, nut, c = motor[0], motor[1], motor[2], motor[3], motor[4]
    count, samples = x.shape[0], knee.shape[0]
    gain, u_max = np.full(count, np.nan), np.full(count, np.inf)
    status = np.zeros(count, dtype=np.int64)
    sin_k, cos_k = np.sin(knee), np.cos(knee)
    for p in range(count):
        cap, spring, a, d, gamma, phi_l, lead_mm, q0 = x[p, 0], x[p, 1], x[p, 2], x[p, 3], x[p, 4], x[p, 5], x[p, 6], x[p, 7]
        lead = lead_mm * 1e-3 / (2.0 * math.pi)
        sin_l, cos_l, cos_g = math.sin(phi_l), math.cos(phi_l), math.cos(gamma)
        ad = a * d
        base = c * c * cos_g * cos_g - c * c + a * a + d * d
        rc = res * cap
        first_sign = 0.0
        squared, int_sq, int_w = q0 * q0, 0.0, 0.0
        prev_ux, prev_w, largest = 0.0, 0.0, 0.0
        code, unreal = FEASIBLE, False
        for i in range(samples):
            s2 = sin_l * cos_k[i] + cos_l * sin_k[i]
            c2 = sin_l * sin_k[i] - cos_l * cos_k[i]
            disc = base - 2.0 * ad * c2
            if not disc > 0.0:
                code = BAD_GEOMETRY
                break
            root = math.sqrt(disc)
            ratio = root / (ad * abs(s2)) if ad * abs(s2) > 0.0 else math.inf
            sign = 1.0 if s2 > 0.0 else -1.0
            if i == 0:
                first_sign = sign
            if not (root - c * cos_g > 0.0 and abs(s2) > DEAD_CENTRE_SIN and sign == first_sign and math.isfinite(ratio)):
                code = BAD_GEOMETRY
                break
            db = ad * s2 / root
            ddb = ad * c2 / root - db * db / root
            sense = -sign
            w = sense * (-db * velocity[i]) / lead
            wd = sense * (ddb * velocity[i] ** 2 - db * accel[i]) / lead
            load = lead * ratio * (moment[i] - spring * knee[i]) - nut * lead * lead * wd
            eta = 1.0
            if model_code == 2:
                eta = force_driven_efficiency if load * w > 0.0 else 1.0 / force_driven_efficiency
            friction = 0.0
            if model_code == 1:
                torque = extension_nm[p] if sense * w > 0.0 else retraction_nm[p]
                friction = torque * (1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0))
            ux = rc / alpha * (jm * wd - eta * load + alpha * alpha / res * w + friction)
            if i > 0:
                int_sq += 0.5 * step_s * (ux * ux + prev_ux * prev_ux)
                int_w += 0.5 * step_s * (ux * w + prev_ux * prev_w)
            prev_ux, prev_w = ux, w
            squared = 2.0 * (-int_sq / rc + alpha / res * int_w) + q0 * q0
            if not squared > 0.0:
                unreal = True  # the geometry is still checked to the end of the stride, as `invert` does
            elif not unreal:
                largest = max(largest, abs(ux / math.sqrt(squared)))
        if code == FEASIBLE and unreal:
            code = UNREAL_U
        status[p] = code
        if code == FEASIBLE or code == U_ABOVE_ONE:
            u_max[p] = largest
            gain[p] = math.sqrt(squared) - q0
            if largest > 1.0:
                status[p] = U_ABOVE_ONE
    return gain, u_max, status
