"""Synthetic walking trials in the log contract, with their ground truth.

A trial is a sequence of strides (heel strike to heel strike).  Stance comes from the
reference gait (amputee-like: knee locked near full extension in stance support, a short
stance flexion under the configured control law), swing from the stride simulator.  Clutch
and embedded-system currents follow dissertation section 5.4.4; the controller label
switches every `switch_every` strides as in the protocol of section 5.4.1.  The ground
truth energies are the noise-free signals integrated by energy.power_integrals between the
true heel strikes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from regenlab_schema import ControllerParams, DeviceProfile

from . import control
from . import drive as drive_model
from .energy import power_integrals
from .errors import ParameterError
from .leg import STANDARD_GRAVITY_M_S2
from .reference_gait import ReferenceStride, reference_stride
from .samples import TrialSamples
from .simulate import SwingInputs, simulate_swing

FloatArray = npt.NDArray[np.float64]
CONFIGURATIONS = ("baseline", "optimized_swing", "optimized_stance_swing")


@dataclass(frozen=True)
class NoiseSpec:
    """Gaussian sensor noise (standard deviations, SI)."""

    knee_angle_rad: float = 0.002
    knee_velocity_rad_s: float = 0.01
    shank_angle_rad: float = 0.002
    shank_velocity_rad_s: float = 0.01
    axial_force_n: float = 3.0
    motor_current_a: float = 0.01
    battery_current_a: float = 0.01
    battery_voltage_v: float = 0.005
    clutch_current_a: float = 0.005


@dataclass(frozen=True)
class ClutchSpec:
    """Solenoid clutches of section 5.4.4 / Fig 5.12: a short full-duty spike, then a PWM hold.

    The hold currents are the coil currents of Fig 5.12 (ring about 0.25 A; carrier scheduled on
    |motor current| against slippage, peaking at about 1.5 A and averaging close to 1 A).  A coil
    held at duty cycle D carries D times its full-duty current and freewheels in the off time, so
    it draws only D times its coil current from the battery: a hold coil current I draws
    I²/`spike_current_a` (its I²·R).  That is what the log's clutch currents are, and it puts the
    clutches at the 4–6 J per stride of Fig 5.13 and section 5.6, the carrier drawing many times
    the ring's energy ("at least four times", section 5.6).
    """

    spike_current_a: float = 2.8  # full-duty coil current V/R_coil, drawn for `spike_duration_s`
    spike_duration_s: float = 0.005  # "a brief spike period (few milliseconds)"
    ring_hold_a: float = 0.25
    carrier_hold_min_a: float = 0.8
    carrier_hold_max_a: float = 1.5
    carrier_full_motor_current_a: float = 6.0  # |i| at which the carrier hold reaches its maximum

    def drawn_current_a(self, coil_current_a: npt.ArrayLike) -> FloatArray:
        """Battery current [A] of a coil held at `coil_current_a` [A] by PWM: duty × coil current,
        the duty being coil / full-duty current (section 5.4.4)."""
        coil = np.asarray(coil_current_a, dtype=np.float64)
        return coil * coil / self.spike_current_a


@dataclass(frozen=True)
class TrialSpec:
    """What to generate.  `strides_per_speed` full strides at each speed, in order."""

    speeds_m_s: tuple[float, ...] = (0.8, 1.0, 1.2)
    strides_per_speed: int = 45
    switch_every: int = 15
    configurations: tuple[str, ...] = CONFIGURATIONS
    sample_rate_hz: float = 500.0
    seed: int = 0
    # Of the stride, ending at toe-off: the double support after the contralateral heel strike
    # (section 5.3.1), from about 50 % of the cycle at 0.8 m/s to toe-off.
    stance_flexion_fraction: float = 0.15
    variability: float = 0.02  # relative stride-to-stride jitter of speed and thigh swing amplitude
    battery_open_circuit_v: float = 16.0
    battery_internal_resistance_ohm: float = 0.08
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    clutch: ClutchSpec = field(default_factory=ClutchSpec)

    def __post_init__(self) -> None:
        if not self.speeds_m_s:
            raise ParameterError("speeds_m_s", "give at least one walking speed")
        for speed in self.speeds_m_s:
            if not 0.6 <= speed <= 1.6:
                raise ParameterError("speeds_m_s", f"{speed} m/s is outside the reference gait's 0.6–1.6 m/s")
        if self.strides_per_speed < 1:
            raise ParameterError("strides_per_speed", f"must be at least 1, got {self.strides_per_speed}")
        if self.switch_every < 1:
            raise ParameterError("switch_every", f"must be at least 1, got {self.switch_every}")
        if not 100.0 <= self.sample_rate_hz <= 5000.0:
            raise ParameterError("sample_rate_hz", f"must be within 100–5000 Hz, got {self.sample_rate_hz}")
        unknown = set(self.configurations) - set(CONFIGURATIONS)
        if unknown:
            raise ParameterError("configurations", f"unknown {sorted(unknown)}; known: {list(CONFIGURATIONS)}")


@dataclass(frozen=True)
class StrideTruth:
    """Ground truth of one full stride."""

    index: int
    t_start_s: float
    t_end_s: float
    toe_off_s: float
    peak_flexion_s: float
    walking_speed_m_s: float
    controller: str
    peak_flexion_rad: float
    joint_mech_j: float
    motor_mech_j: float
    electrical_j: float
    battery_j: float
    clutch_j: float
    embedded_j: float


@dataclass(frozen=True)
class SyntheticTrial:
    samples: TrialSamples
    truth: tuple[StrideTruth, ...]
    spec: TrialSpec
    params: ControllerParams = field(default_factory=ControllerParams)  #: the control laws it was walked under

    def truth_dict(self) -> dict[str, object]:
        from dataclasses import asdict

        return {
            "spec": {"speeds_m_s": list(self.spec.speeds_m_s), "strides_per_speed": self.spec.strides_per_speed,
                     "switch_every": self.spec.switch_every, "sample_rate_hz": self.spec.sample_rate_hz,
                     "seed": self.spec.seed},
            "params": self.params.model_dump(),
            "strides": [asdict(stride) for stride in self.truth],
        }


@dataclass(frozen=True)
class _SwingTrace:
    """Simulated swing on the simulator's grid, times from the stride's heel strike."""

    t_s: FloatArray
    knee_angle_rad: FloatArray
    knee_velocity_rad_s: FloatArray
    motor_current_a: FloatArray
    knee_damping_nms_rad: FloatArray
    t_peak_s: float


@dataclass
class _Stride:
    """Noise-free signals of one stride on the log grid, heel strike at local t = 0."""

    t_s: FloatArray
    signals: dict[str, np.ndarray]
    toe_off_s: float
    peak_flexion_s: float
    walking_speed_m_s: float
    controller: str


def generate_trial(
    spec: TrialSpec, device: DeviceProfile | None = None, params: ControllerParams | None = None
) -> SyntheticTrial:
    """Generate a trial: a partial stride, the planned full strides, and a partial stride; swing
    by (5.4) under the control laws (5.5)–(5.9), clutch and embedded-system currents of section
    5.4.4, the controller switching as in the protocol of section 5.4.1."""
    device = device or DeviceProfile()
    params = params or ControllerParams()
    rng = np.random.default_rng(spec.seed)
    plan = _stride_plan(spec)
    plan = [plan[0], *plan, plan[-1]]  # partial lead-in and tail, dropped by any analysis
    strides = [_build_stride(speed, configuration, spec, device, params, rng) for speed, configuration in plan]
    return replace(_assemble(strides, spec, device, rng), params=params)


def _stride_plan(spec: TrialSpec) -> list[tuple[float, str]]:
    plan = []
    for speed in spec.speeds_m_s:
        for k in range(spec.strides_per_speed):
            configuration = spec.configurations[(k // spec.switch_every) % len(spec.configurations)]
            plan.append((speed, configuration))
    return plan


@lru_cache(maxsize=256)
def _reference(speed_m_s: float) -> ReferenceStride:
    return reference_stride(speed_m_s)


def _build_stride(
    nominal_speed_m_s: float,
    configuration: str,
    spec: TrialSpec,
    device: DeviceProfile,
    params: ControllerParams,
    rng: np.random.Generator,
) -> _Stride:
    jitter_speed, jitter_amplitude = spec.variability * rng.standard_normal(2)
    speed = round(float(np.clip(nominal_speed_m_s * (1.0 + jitter_speed), 0.6, 1.6)), 3)
    ref = _reference(speed)
    thigh_angle = ref.thigh_angle_rad.mean() + (1.0 + jitter_amplitude) * (ref.thigh_angle_rad - ref.thigh_angle_rad.mean())
    thigh_velocity = (1.0 + jitter_amplitude) * ref.thigh_velocity_rad_s
    t = np.arange(int(round(ref.stride_duration_s * spec.sample_rate_hz))) / spec.sample_rate_hz
    onset_s = ref.toe_off_s - spec.stance_flexion_fraction * ref.stride_duration_s
    swing = _simulate_swing(ref, thigh_angle, thigh_velocity, configuration, speed, device, params)
    knee, knee_velocity = _knee_motion(t, onset_s, ref.toe_off_s, swing)
    signals: dict[str, np.ndarray] = {
        "knee_angle_rad": knee,
        "knee_velocity_rad_s": knee_velocity,
        "thigh_angle_rad": np.interp(t, ref.t_s, thigh_angle),
    }
    signals["shank_angle_rad"] = signals["thigh_angle_rad"] - knee
    signals["shank_velocity_rad_s"] = np.interp(t, ref.t_s, thigh_velocity) - knee_velocity
    signals["axial_force_n"] = _axial_force(t, onset_s, ref.toe_off_s, device.patient_body_mass_kg)
    damping = _stance_flexion_damping(configuration, signals, speed, device, params)
    in_swing = t >= ref.toe_off_s
    damping[in_swing] = np.interp(t[in_swing], swing.t_s, swing.knee_damping_nms_rad)
    current = drive_model.current_for_knee_damping(knee, knee_velocity, damping, device.drive)
    current[in_swing] = np.interp(t[in_swing], swing.t_s, swing.motor_current_a)
    signals["commanded_damping_nms_rad"] = damping
    signals["motor_current_a"] = current
    signals["motor_velocity_rad_s"] = drive_model.transmission_ratio(knee, device.drive) * knee_velocity
    signals["walking_speed_m_s"] = np.full(t.shape, speed)
    signals["controller"] = np.full(t.shape, configuration, dtype=object)
    signals["gait_phase"] = _phase_labels(t, onset_s, ref.toe_off_s, swing.t_peak_s)
    _add_clutches(signals, t, onset_s, swing.t_peak_s, spec.clutch)
    return _Stride(t, signals, ref.toe_off_s, swing.t_peak_s, speed, configuration)


def _simulate_swing(
    ref: ReferenceStride,
    thigh_angle_rad: FloatArray,
    thigh_velocity_rad_s: FloatArray,
    configuration: str,
    speed_m_s: float,
    device: DeviceProfile,
    params: ControllerParams,
) -> _SwingTrace:
    swing = ref.t_s >= ref.toe_off_s
    inputs = SwingInputs(
        t_s=ref.t_s[swing] - ref.t_s[swing][0],
        thigh_angle_rad=thigh_angle_rad[swing],
        thigh_velocity_rad_s=thigh_velocity_rad_s[swing],
        knee_accel_x_m_s2=ref.knee_accel_x_m_s2[swing],
        knee_accel_y_m_s2=ref.knee_accel_y_m_s2[swing],
        initial_knee_angle_rad=float(ref.knee_angle_rad[swing][0]),
        initial_knee_velocity_rad_s=float(np.interp(ref.toe_off_s, ref.t_s, np.gradient(ref.knee_angle_rad, ref.t_s))),
        walking_speed_m_s=speed_m_s,
    )
    result = simulate_swing(inputs, configuration, device, params)
    t0 = float(ref.t_s[swing][0])
    return _SwingTrace(
        t_s=np.asarray(result.t_s).reshape(-1) + t0,
        knee_angle_rad=np.asarray(result.knee_angle_rad)[0],
        knee_velocity_rad_s=np.asarray(result.knee_velocity_rad_s)[0],
        motor_current_a=np.asarray(result.motor_current_a)[0],
        knee_damping_nms_rad=np.asarray(result.knee_damping_nms_rad)[0],
        t_peak_s=float(np.ravel(result.t_peak_s)[0]) + t0,
    )


def _knee_motion(t: FloatArray, onset_s: float, toe_off_s: float, swing: _SwingTrace) -> tuple[FloatArray, FloatArray]:
    """Locked knee in stance support, a cubic Hermite flexion in stance flexion that meets the
    simulated swing's initial angle and velocity at toe-off, then the simulated swing."""
    theta_to, omega_to = float(swing.knee_angle_rad[0]), float(swing.knee_velocity_rad_s[0])
    duration = toe_off_s - onset_s
    s = np.clip((t - onset_s) / duration, 0.0, 1.0)
    knee = theta_to * (3 * s**2 - 2 * s**3) + omega_to * duration * (s**3 - s**2)
    velocity = (theta_to * (6 * s - 6 * s**2) + omega_to * duration * (3 * s**2 - 2 * s)) / duration
    in_swing = t >= toe_off_s
    knee[in_swing] = np.interp(t[in_swing], swing.t_s, swing.knee_angle_rad)
    velocity[in_swing] = np.interp(t[in_swing], swing.t_s, swing.knee_velocity_rad_s)
    return knee, velocity


def _axial_force(t: FloatArray, onset_s: float, toe_off_s: float, body_mass_kg: float) -> FloatArray:
    """Shank axial load [N]: a fast rise at heel strike, a body-weight plateau with a mild double
    hump, unloading through stance flexion to zero at toe-off, zero in swing."""
    weight = body_mass_kg * STANDARD_GRAVITY_M_S2
    u = np.clip(t / onset_s, 0.0, 1.0)
    support = weight * (1.0 - np.exp(-t / 0.012)) * (1.0 + 0.1 * np.cos(3.0 * math.pi * u))
    at_onset = weight * (1.0 - math.exp(-onset_s / 0.012)) * (1.0 + 0.1 * math.cos(3.0 * math.pi))
    s = np.clip((t - onset_s) / (toe_off_s - onset_s), 0.0, 1.0)
    force = np.where(t < onset_s, support, at_onset * (1.0 - s**2))
    return np.where(t < toe_off_s, force, 0.0)


def _stance_flexion_damping(
    configuration: str, signals: dict[str, np.ndarray], speed_m_s: float, device: DeviceProfile, params: ControllerParams
) -> FloatArray:
    """Commanded knee damping [N·m·s/rad] before toe-off: none in stance support (high gear),
    the configuration's stance-flexion law in stance flexion; saturated to the passive limit."""
    knee = signals["knee_angle_rad"]
    flexing = (signals["knee_velocity_rad_s"] > 0.0) & (knee > 0.0)
    commanded = control.stance_flexion_damping_knee(
        control.configuration(configuration), signals["axial_force_n"], knee, speed_m_s, params, device.drive
    )
    limited = control.saturate_knee_damping(commanded, knee, device.drive).knee_damping_nms_rad
    return np.where(flexing, limited, 0.0)


def _phase_labels(t: FloatArray, onset_s: float, toe_off_s: float, peak_s: float) -> np.ndarray:
    labels = np.full(t.shape, "stance_support", dtype=object)
    labels[t >= onset_s] = "stance_flexion"
    labels[t >= toe_off_s] = "swing_flexion"
    labels[t >= peak_s] = "swing_extension"
    return labels


def _add_clutches(signals: dict[str, np.ndarray], t: FloatArray, onset_s: float, peak_s: float, clutch: ClutchSpec) -> None:
    """Both clutches energise at step initiation (stance flexion onset) with a full-duty spike;
    the ring clutch releases at peak flexion, the carrier holds until heel strike with a hold
    current scheduled on |motor current| (section 5.4.4).  Logged: the current drawn from the battery."""
    spike = (t >= onset_s) & (t < onset_s + clutch.spike_duration_s)
    engaged = t >= onset_s
    ring = np.where(engaged & (t < peak_s), clutch.ring_hold_a, 0.0)
    schedule = np.clip(np.abs(signals["motor_current_a"]) / clutch.carrier_full_motor_current_a, 0.0, 1.0)
    carrier = np.where(engaged, clutch.carrier_hold_min_a + (clutch.carrier_hold_max_a - clutch.carrier_hold_min_a) * schedule, 0.0)
    signals["clutch_ring_current_a"] = np.where(spike, clutch.spike_current_a, clutch.drawn_current_a(ring))
    signals["clutch_carrier_current_a"] = np.where(spike, clutch.spike_current_a, clutch.drawn_current_a(carrier))


def _assemble(strides: list[_Stride], spec: TrialSpec, device: DeviceProfile, rng: np.random.Generator) -> SyntheticTrial:
    dt = 1.0 / spec.sample_rate_hz
    starts = np.cumsum([0] + [len(stride.t_s) for stride in strides])
    clean = {name: np.concatenate([stride.signals[name] for stride in strides]) for name in strides[0].signals}
    t = np.arange(starts[-1]) * dt
    _add_battery(clean, device, spec)
    # Keep the second half of the lead-in stride and the first half of the tail stride.
    first = starts[0] + len(strides[0].t_s) // 2
    last = starts[-2] + len(strides[-1].t_s) // 2
    truth = tuple(
        _truth(k, strides[k + 1], t, clean, int(starts[k + 1]), int(starts[k + 2]), device) for k in range(len(strides) - 2)
    )
    kept = slice(first, last)
    signals = {name: values[kept] for name, values in clean.items()}
    _add_noise(signals, spec.noise, rng)
    origin = float(t[first])
    samples = TrialSamples(t_s=t[kept] - origin, signals=signals, device=device, source="synthetic")
    shifted = tuple(_shift(stride, origin) for stride in truth)
    return SyntheticTrial(samples=samples, truth=shifted, spec=spec)


def _add_battery(signals: dict[str, np.ndarray], device: DeviceProfile, spec: TrialSpec) -> None:
    """Battery current and voltage: motor electrical power (5.3), embedded system and clutches
    drawn from a cell stack with an internal resistance (discharge positive)."""
    drive = device.drive
    motor_power = drive_model.motor_electrical_power(
        signals["knee_angle_rad"], signals["knee_velocity_rad_s"], signals["motor_current_a"], drive
    )
    clutch_current = signals["clutch_carrier_current_a"] + signals["clutch_ring_current_a"]
    open_circuit = spec.battery_open_circuit_v
    approximate = (motor_power + drive.embedded_power_w) / open_circuit + clutch_current
    voltage = open_circuit - spec.battery_internal_resistance_ohm * approximate
    signals["battery_voltage_v"] = voltage
    signals["battery_current_a"] = (motor_power + drive.embedded_power_w) / voltage + clutch_current


def _truth(
    index: int, stride: _Stride, t: FloatArray, clean: dict[str, np.ndarray], start: int, end: int, device: DeviceProfile
) -> StrideTruth:
    window = slice(start, end + 1)  # trapezoids up to the next heel strike sample
    tw = t[window]
    energies = power_integrals(
        tw, clean["knee_angle_rad"][window], clean["knee_velocity_rad_s"][window], clean["motor_current_a"][window], device.drive
    )
    voltage = clean["battery_voltage_v"][window]
    clutch = clean["clutch_carrier_current_a"][window] + clean["clutch_ring_current_a"][window]
    duration = float(tw[-1] - tw[0])
    return StrideTruth(
        index=index,
        t_start_s=float(tw[0]),
        t_end_s=float(tw[-1]),
        toe_off_s=float(tw[0]) + stride.toe_off_s,
        peak_flexion_s=float(tw[0]) + stride.peak_flexion_s,
        walking_speed_m_s=stride.walking_speed_m_s,
        controller=stride.controller,
        peak_flexion_rad=float(np.max(stride.signals["knee_angle_rad"])),
        joint_mech_j=float(energies.joint_mech_j),
        motor_mech_j=float(energies.motor_mech_j),
        electrical_j=float(energies.electrical_j),
        battery_j=float(np.trapezoid(voltage * clean["battery_current_a"][window], tw)),
        clutch_j=float(np.trapezoid(voltage * clutch, tw)),
        embedded_j=device.drive.embedded_power_w * duration,
    )


def _shift(stride: StrideTruth, origin_s: float) -> StrideTruth:
    from dataclasses import replace

    return replace(
        stride,
        t_start_s=stride.t_start_s - origin_s,
        t_end_s=stride.t_end_s - origin_s,
        toe_off_s=stride.toe_off_s - origin_s,
        peak_flexion_s=stride.peak_flexion_s - origin_s,
    )


def _add_noise(signals: dict[str, np.ndarray], noise: NoiseSpec, rng: np.random.Generator) -> None:
    sigma = {
        "knee_angle_rad": noise.knee_angle_rad,
        "knee_velocity_rad_s": noise.knee_velocity_rad_s,
        "thigh_angle_rad": noise.knee_angle_rad,
        "shank_angle_rad": noise.shank_angle_rad,
        "shank_velocity_rad_s": noise.shank_velocity_rad_s,
        "axial_force_n": noise.axial_force_n,
        "motor_current_a": noise.motor_current_a,
        "battery_current_a": noise.battery_current_a,
        "battery_voltage_v": noise.battery_voltage_v,
        "clutch_carrier_current_a": noise.clutch_current_a,
        "clutch_ring_current_a": noise.clutch_current_a,
    }
    for name, std in sigma.items():
        values = signals[name]
        signals[name] = values + std * rng.standard_normal(values.shape)
