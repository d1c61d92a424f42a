"""What a swing simulation answers: the sampled trajectories, the events and the energies per
phase, computed by `energy.power_integrals` on the simulated samples — the rule used for
measured strides."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams

from ..actuator import Actuator
from ..energy import PowerIntegrals, integrate_powers
from ..pwm import knee_drive

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_ENERGY_FIELDS = ("joint_mech_j", "motor_mech_j", "electrical_j")
# Sets post-processed together: small enough that the temporaries stay in cache.
_CHUNK = 128


@dataclass(frozen=True)
class SwingResult:
    """Simulated swings; sample arrays (n_sets, n_steps), per-set arrays (n_sets,)."""

    configuration: str
    t_s: FloatArray
    thigh_angle_rad: FloatArray
    knee_angle_rad: FloatArray
    knee_velocity_rad_s: FloatArray
    shank_angle_rad: FloatArray
    shank_velocity_rad_s: FloatArray
    motor_current_a: FloatArray
    knee_damping_nms_rad: FloatArray  # realised: the saturated command, or n²·|z(u, ω)| with a PWM drive
    commanded_damping_nms_rad: FloatArray  # law output before saturation
    saturated: BoolArray
    phase: npt.NDArray[np.int8]  # PHASE_SWING_FLEXION / _EXTENSION / _AT_EXTENSION_STOP
    peak_index: IntArray
    peak_flexion_rad: FloatArray
    t_peak_s: FloatArray
    reached_peak: BoolArray
    reached_stop: BoolArray
    terminal_knee_velocity_rad_s: FloatArray
    n_saturated: IntArray
    swing_flexion: PowerIntegrals
    swing_extension: PowerIntegrals
    swing: PowerIntegrals  # sum of the two phases
    drive_model: PwmDriveParams | None = None  # None: the ideal damper
    pwm: knee_drive.PwmSwingRecord | None = None  # what the PWM drive did, with a drive model

    @property
    def n_sets(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def terminal_knee_angle_rad(self) -> FloatArray:
        """θ_K at heel strike (0 when the leg reached the extension stop) [rad]."""
        return self.knee_angle_rad[:, -1]

    @property
    def regeneration_efficiency(self) -> FloatArray:
        """E_E / E_K over the whole swing (both negative when regenerating)."""
        return np.asarray(self.swing.electrical_j) / np.asarray(self.swing.joint_mech_j)


def phase_energies(t: FloatArray, knee: FloatArray, knee_vel: FloatArray, current: FloatArray, t_peak: FloatArray,
                   actuator: Actuator, supply_power_w: FloatArray | None = None) -> FloatArray:
    """Energies over [toe-off, peak] and [peak, heel strike] -> (phase, field, set): the fields of
    `PowerIntegrals`, then with `supply_power_w` the energy into the supply −∫P dt of (3.24)."""
    n_fields = len(_ENERGY_FIELDS) + (supply_power_w is not None)
    out = np.empty((2, n_fields, t.shape[0]))
    for start in range(0, t.shape[0], _CHUNK):
        c = slice(start, start + _CHUNK)
        out[:, :, c] = _phase_integrals(t[c], knee[c], knee_vel[c], current[c], t_peak[c], actuator,
                                        None if supply_power_w is None else supply_power_w[c])
    return out


def _phase_integrals(t: FloatArray, knee: FloatArray, knee_vel: FloatArray, current: FloatArray, t_peak: FloatArray,
                     actuator: Actuator, supply_power_w: FloatArray | None) -> FloatArray:
    """`energy.power_integrals` over both windows in one call: time clipped to each window (axis 0)
    makes every interval outside it weigh zero."""
    windows = np.stack([np.minimum(t, t_peak[:, None]), np.maximum(t, t_peak[:, None])])
    both = integrate_powers(windows, actuator.power_signals(knee, knee_vel, current))
    fields = [np.asarray(getattr(both, f)) for f in _ENERGY_FIELDS]
    if supply_power_w is not None:
        fields.append(-np.trapezoid(supply_power_w, windows, axis=-1))
    return np.stack(fields, axis=1)
