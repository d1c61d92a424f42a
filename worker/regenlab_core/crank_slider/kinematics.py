"""Crank-slider kinematics of the crank-slider paper, (W1)–(W3), with the general offset c.

Fig 2: links a and d meet at the crank pivot; the ballscrew of variable length b runs at the
angle γ to the offset link c.  (W1) gives the crank angle θ_2 from b; RegenLab inverts it
for b from θ_2, which the knee angle sets through (W2), θ_2 = π − ϕ_l − ϕ_k.  Squaring (W1)
(cos(θ_2 − π) = −cos θ_2) gives the law of cosines

    b² + 2bc·cos γ + c² − a² − d² + 2ad·cos θ_2 = 0,
    b = −c·cos γ + √D,   D = c²cos²γ − c² + a² + d² − 2ad·cos θ_2,

and (W3) becomes G = dθ_2/db = (b + c cos γ) / (ad·|sin θ_2|) = √D / (ad·|sin θ_2|) > 0.
A design is feasible when b is real and positive (D > 0, b > 0) and G is real and finite
over the whole stride: the argument of (W1)'s arccos stays inside (−1, 1), i.e. sin θ_2 ≠ 0
and keeps one sign (the mechanism never passes a dead centre).

Every function broadcasts: the knee trajectory along the last axis, designs along the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: |sin θ_2| below this is a dead centre: G of (W3) beyond ~1/(ad·1e-9) is not a real ratio
DEAD_CENTRE_SIN = 1e-9


def crank_angle_rad(knee_angle_rad: npt.ArrayLike, phi_l_rad: npt.ArrayLike) -> FloatArray:
    """θ_2 = π − ϕ_l − ϕ_k, the knee–crank relation (W2) [rad]."""
    return np.pi - np.asarray(phi_l_rad, dtype=np.float64) - np.asarray(knee_angle_rad, dtype=np.float64)


def screw_discriminant_m2(theta2_rad: npt.ArrayLike, a_m: npt.ArrayLike, d_m: npt.ArrayLike,
                          c_m: npt.ArrayLike, gamma_rad: npt.ArrayLike) -> FloatArray:
    """D of b = −c cos γ + √D, (W1) solved for b [m²]; b is real where D ≥ 0."""
    c, cg = np.asarray(c_m), np.cos(gamma_rad)
    return c**2 * cg**2 - c**2 + np.asarray(a_m) ** 2 + np.asarray(d_m) ** 2 - 2.0 * np.asarray(a_m) * np.asarray(d_m) * np.cos(theta2_rad)


def screw_length_m(theta2_rad: npt.ArrayLike, a_m: npt.ArrayLike, d_m: npt.ArrayLike,
                   c_m: npt.ArrayLike, gamma_rad: npt.ArrayLike) -> FloatArray:
    """Ballscrew length b from θ_2, (W1) inverted (NaN where b is not real) [m]."""
    disc = screw_discriminant_m2(theta2_rad, a_m, d_m, c_m, gamma_rad)
    with np.errstate(invalid="ignore"):
        return -np.asarray(c_m) * np.cos(gamma_rad) + np.sqrt(disc)


def crank_angle_from_screw_rad(b_m: npt.ArrayLike, a_m: npt.ArrayLike, d_m: npt.ArrayLike,
                               c_m: npt.ArrayLike, gamma_rad: npt.ArrayLike) -> FloatArray:
    """θ_2 = π + arccos((−a² + b² + 2bc cos γ + c² − d²) / (2ad)), (W1) [rad] (NaN off its domain)."""
    b, c, a, d = (np.asarray(v, dtype=np.float64) for v in (b_m, c_m, a_m, d_m))
    with np.errstate(invalid="ignore"):
        return np.pi + np.arccos((-(a**2) + b**2 + 2 * b * c * np.cos(gamma_rad) + c**2 - d**2) / (2 * a * d))


def crank_ratio_rad_per_m(b_m: npt.ArrayLike, a_m: npt.ArrayLike, d_m: npt.ArrayLike,
                          c_m: npt.ArrayLike, gamma_rad: npt.ArrayLike) -> FloatArray:
    """G = dθ_2/db = (b + c cos γ) / (ad·√(1 − X²)), X the arccos argument of (W1), (W3) [rad/m]."""
    b, c, a, d = (np.asarray(v, dtype=np.float64) for v in (b_m, c_m, a_m, d_m))
    x = (-(a**2) + b**2 + 2 * b * c * np.cos(gamma_rad) + c**2 - d**2) / (2 * a * d)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (b + c * np.cos(gamma_rad)) / (a * d * np.sqrt(1.0 - x**2))


@dataclass(frozen=True)
class MotorMotion:
    """The ballscrew and motor motion that realise a knee trajectory, (W1)–(W4).

    `sense` is σ = −sign(sin θ_2): θ̇_m = σ·ḃ/l, so that ϕ̇_k = G·l·θ̇_m (W4) with G > 0.
    `feasible` is per design (the trajectory axis reduced); `reason` says what failed."""

    screw_length_m: FloatArray
    crank_ratio_rad_per_m: FloatArray
    motor_velocity_rad_s: FloatArray
    motor_accel_rad_s2: FloatArray
    sense: FloatArray
    feasible: BoolArray
    reason: npt.NDArray[np.str_]


def motor_motion(knee_angle_rad: FloatArray, knee_velocity_rad_s: FloatArray, knee_accel_rad_s2: FloatArray,
                 a_m: npt.ArrayLike, d_m: npt.ArrayLike, c_m: npt.ArrayLike, gamma_rad: npt.ArrayLike,
                 phi_l_rad: npt.ArrayLike, lead_m_per_rad: npt.ArrayLike) -> MotorMotion:
    """θ̇_m, θ̈_m of the motor for ϕ_k(t): (W2), b(θ_2) from (W1), ϕ̇_k = G·l·θ̇_m (W4), G from (W3).

    With b' = db/dθ_2 = ad·sin θ_2/√D and b'' = ad·cos θ_2/√D − (ad·sin θ_2)²/D^{3/2},
    ḃ = −b'·ϕ̇_k and b̈ = b''·ϕ̇_k² − b'·ϕ̈_k (θ̇_2 = −ϕ̇_k); θ̇_m = σḃ/l, θ̈_m = σb̈/l."""
    a, d = np.asarray(a_m, dtype=np.float64), np.asarray(d_m, dtype=np.float64)
    # θ_2 = π − (ϕ_l + ϕ_k): sin θ_2 = sin(ϕ_l + ϕ_k), cos θ_2 = −cos(ϕ_l + ϕ_k), by angle addition so
    # that a batch of designs needs no trigonometry on the (designs × stride) grid
    sin_k, cos_k = np.sin(knee_angle_rad), np.cos(knee_angle_rad)
    sin_l, cos_l = np.sin(phi_l_rad), np.cos(phi_l_rad)
    sin2 = sin_l * cos_k + cos_l * sin_k
    cos2 = sin_l * sin_k - cos_l * cos_k
    ad = a * d
    c, cos_g = np.asarray(c_m, dtype=np.float64), np.cos(gamma_rad)
    disc = (c**2 * cos_g**2 - c**2 + a**2 + d**2) - 2.0 * ad * cos2
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(disc)
        b = root - c * cos_g
        ratio = root / (ad * np.abs(sin2))
        db = ad * sin2 / root
        ddb = ad * cos2 / root - db**2 / root
    sense = -np.sign(sin2)
    b_dot = -db * knee_velocity_rad_s
    b_ddot = ddb * knee_velocity_rad_s**2 - db * knee_accel_rad_s2
    lead = np.asarray(lead_m_per_rad, dtype=np.float64)
    feasible, reason = _feasibility(disc, b, sin2, ratio)
    return MotorMotion(b, ratio, sense * b_dot / lead, sense * b_ddot / lead, sense, feasible, reason)


def _feasibility(disc: FloatArray, b: FloatArray, sin2: FloatArray,
                 ratio: FloatArray) -> tuple[BoolArray, npt.NDArray[np.str_]]:
    """Real b (D > 0, b > 0) and real, finite G (sin θ_2 away from 0, one sign) over the stride."""
    real_b = np.all(disc > 0.0, axis=-1) & np.all(np.nan_to_num(b, nan=-1.0) > 0.0, axis=-1)
    away = np.all(np.abs(sin2) > DEAD_CENTRE_SIN, axis=-1)
    one_side = (np.all(sin2 > 0.0, axis=-1) | np.all(sin2 < 0.0, axis=-1)) & np.all(np.isfinite(ratio), axis=-1)
    reason = np.where(~real_b, "ballscrew length b is not real and positive over the stride (W1)",
                      np.where(~(away & one_side), "G of (W3) is not real: the crank passes a dead centre (sin θ_2 = 0)",
                               ""))
    return real_b & away & one_side, reason
