"""`TrialSamples`: one trial's signals as column arrays, the form every analysis consumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from regenlab_schema import DeviceProfile

FloatArray = npt.NDArray[np.float64]

REQUIRED_FIELDS: tuple[str, ...] = (
    "knee_angle_rad",
    "knee_velocity_rad_s",
    "shank_angle_rad",
    "shank_velocity_rad_s",
    "axial_force_n",
    "motor_current_a",
    "battery_current_a",
    "battery_voltage_v",
)
OPTIONAL_NUMERIC_FIELDS: tuple[str, ...] = (
    "thigh_angle_rad",
    "motor_velocity_rad_s",
    "clutch_carrier_current_a",
    "clutch_ring_current_a",
    "commanded_damping_nms_rad",
    "walking_speed_m_s",
    "shank_accel_x_m_s2",
    "shank_accel_y_m_s2",
)
OPTIONAL_TEXT_FIELDS: tuple[str, ...] = ("gait_phase", "controller")


@dataclass
class TrialSamples:
    """Time-ordered samples of one trial.

    `t_s` is strictly increasing [s]; `signals` maps every field present in the log to an
    array of the same length (numeric fields float64, text fields object arrays).
    """

    t_s: FloatArray
    signals: dict[str, np.ndarray]
    device: DeviceProfile = field(default_factory=DeviceProfile)
    source: str = ""
    warnings: list[str] = field(default_factory=list)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def get(self, name: str) -> np.ndarray | None:
        return self.signals.get(name)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def sample_rate_hz(self) -> float:
        if len(self) < 2:
            return 0.0
        return float((len(self) - 1) / (self.t_s[-1] - self.t_s[0]))
