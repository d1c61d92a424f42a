"""A crank-slider design of the crank-slider paper on the 3D leg: its links placed by (W1)–(W2),
and the stride it replays (Winter's cadence average, the knee as simulated under the design's u).

Fig 2's frame, as `explorer.mechanism_geometry` draws it: the link d runs up the thigh from the
knee to the screw's mount, the link a is fixed to the shank and turned from d by the crank angle
θ_2 = π − ϕ_l − ϕ_k of (W2), and the ballscrew runs from d's end along the offset c, then b at
γ to c, to a's end, b from (W1).  In the angle convention of (5.4) (segment angles from the
downward vertical, forward positive) d points along θ_T + π and a along θ_S − ϕ_l; the leg
`leg_scene` draws turns that frame with the thigh, so the 2D drawing of the actuator page and
this scene are one mechanism.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from regenlab_schema import CrankSliderDesign

from .. import leg_scene
from ..leg_scene import ActuatorPlacement, Joints, StrideMotion
from ..reference_gait import load_fit, toe_off_fraction
from .gait_input import CADENCE_SOURCE_NAMES, KneeGait
from .kinematics import crank_angle_rad, crank_ratio_rad_per_m, screw_length_m
from .simulation import Simulation

FloatArray = npt.NDArray[np.float64]

__all__ = ["CrankSliderMount", "simulated_stride_motion"]


@dataclass(frozen=True)
class CrankSliderMount:
    """A crank-slider design on the leg: links a (on the shank) and d (up the thigh), offset c [m],
    γ and ϕ_l [rad], and the screw lead l [m/rad]."""

    a_m: float
    d_m: float
    offset_c_m: float
    gamma_rad: float
    phi_l_rad: float
    lead_m_per_rad: float

    @classmethod
    def of(cls, design: CrankSliderDesign, offset_c_m: float) -> CrankSliderMount:
        return cls(a_m=design.a_m, d_m=design.d_m, offset_c_m=offset_c_m, gamma_rad=design.gamma_rad,
                   phi_l_rad=design.phi_l_rad, lead_m_per_rad=design.lead_mm_per_rev * 1e-3 / (2.0 * math.pi))

    def screw_length_m(self, knee_angle_rad: npt.ArrayLike) -> FloatArray:
        """b at the knee angle: θ_2 of (W2), then (W1) solved for b [m]."""
        theta2 = crank_angle_rad(knee_angle_rad, self.phi_l_rad)
        return screw_length_m(theta2, self.a_m, self.d_m, self.offset_c_m, self.gamma_rad)

    def motor_to_knee_ratio(self, knee_angle_rad: npt.ArrayLike) -> FloatArray:
        """θ̇_m/ϕ̇_k = 1/(G·l), G of (W3) at b of (W1) [-] (ϕ̇_k = G·l·θ̇_m, (W4))."""
        b = self.screw_length_m(knee_angle_rad)
        g = crank_ratio_rad_per_m(b, self.a_m, self.d_m, self.offset_c_m, self.gamma_rad)
        return 1.0 / (g * self.lead_m_per_rad)

    def place(self, joints: Joints, width_m: float) -> ActuatorPlacement:
        """d up the thigh to the mount, a on the shank at ϕ_l behind its axis (so that the angle
        from d to a is θ_2 of (W2)), c from the mount, and the screw b of (W1) from c's end to a's."""
        mount = joints.knee_m + self.d_m * leg_scene.segment_direction(joints.thigh_angle_rad + np.pi)
        pin = joints.knee_m + self.a_m * leg_scene.segment_direction(joints.shank_angle_rad - self.phi_l_rad)
        b = self.screw_length_m(joints.knee_angle_rad)
        offset_end = mount + self.offset_c_m * leg_scene.segment_direction(self._offset_angle(mount, pin, b))
        d_node, d_centre, d_q = leg_scene.link_node("actuator/mount", joints.knee_m, mount, self.d_m, 0.5 * width_m)
        a_node, a_centre, a_q = leg_scene.link_node("actuator/crank", joints.knee_m, pin, self.a_m, width_m)
        nodes, position, wxyz = leg_scene.screw_placement(offset_end, pin, width_m)
        links = {"actuator/mount": (d_node, d_centre, d_q), "actuator/crank": (a_node, a_centre, a_q)}
        if self.offset_c_m > 0.0:
            links["actuator/offset"] = leg_scene.link_node("actuator/offset", mount, offset_end, self.offset_c_m,
                                                           0.5 * width_m)
        return ActuatorPlacement(
            nodes=tuple(node for node, _, _ in links.values()) + nodes,
            position_m={name: centre for name, (_, centre, _) in links.items()} | position,
            wxyz={name: q for name, (_, _, q) in links.items()} | wxyz,
            screw_length_m=b, ratio=self.motor_to_knee_ratio(joints.knee_angle_rad))

    def _offset_angle(self, mount: FloatArray, pin: FloatArray, b: FloatArray) -> FloatArray:
        """Segment angle of c: the mount-to-pin chord is c + b with b at γ to c, so c lies the
        chord's angle to c + b from the chord (the turn `explorer.mechanism_geometry` makes)."""
        chord = leg_scene.line_angle(pin - mount)
        turn = np.arctan2(b * np.sin(self.gamma_rad), self.offset_c_m + b * np.cos(self.gamma_rad))
        return chord + turn  # a segment angle is Fig 2's (x forward, up) angle + π/2: the same sense


def _stance_flexion_onset_s(t_s: FloatArray, knee_angle_rad: FloatArray, toe_off_s: float) -> float:
    """The knee's last minimum before toe-off, where the knee breaks into the flexion that
    carries it into swing [s]."""
    stance = np.flatnonzero(t_s < toe_off_s)
    if stance.size < 3:
        return toe_off_s
    knee = knee_angle_rad[stance]
    minima = np.flatnonzero((knee[1:-1] <= knee[:-2]) & (knee[1:-1] < knee[2:])) + 1
    return float(t_s[stance[minima[-1]]]) if minima.size else toe_off_s


def simulated_stride_motion(gait: KneeGait, simulation: Simulation, capacitance_f: float,
                            frames: int = leg_scene.FRAMES_PER_STRIDE) -> StrideMotion:
    """The stride a design replays: the knee as simulated under its u, the thigh at Winter's hip
    angle of the same cadence (pelvic tilt neglected), and as the power the capacitor's charging
    with the sign of P_E (5.3), −q_C·q̇_C/C of (W6) (negative while it charges) [W].

    Phases as `leg_scene.PHASES`: toe-off from `reference_gait.toe_off_fraction` of the stride
    duration, stance flexion from the knee's last minimum before it, peak flexion the swing's
    largest knee angle."""
    t = simulation.t_s
    knee, charge = simulation.knee_angle_rad[0], simulation.charge_c[0]
    period = gait.stride_duration_s
    at = np.linspace(0.0, period, frames)
    hip = load_fit().cadence(CADENCE_SOURCE_NAMES[gait.cadence]).hip_angle_rad
    capacitor_w = charge * np.gradient(charge, t) / capacitance_f
    toe_off_s = toe_off_fraction(period) * period
    onset_s = _stance_flexion_onset_s(t, knee, toe_off_s)
    swing = t >= toe_off_s
    peak_s = float(t[swing][np.argmax(knee[swing])]) if swing.any() else period
    fractions = np.diff([0.0, onset_s, toe_off_s, peak_s, period]) / period
    return StrideMotion(time_s=at, knee_angle_rad=np.interp(at, t, knee), thigh_angle_rad=hip.evaluate(at / period),
                        electrical_power_w=-np.interp(at, t, capacitor_w),
                        phase=leg_scene.phase_labels(list(fractions), 100.0 * at / period))
