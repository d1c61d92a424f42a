"""`simulate_swing`: set up the batch, the actuator and the law rows, run the compiled
integrator, and assemble the `SwingResult`."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from regenlab_schema import ControllerParams, DeviceProfile, PwmDriveParams

from .. import control
from .. import knee_physics as kp
from ..actuator import EctLowGearDrive
from ..energy import PowerIntegrals
from ..leg import STANDARD_GRAVITY_M_S2
from ..pwm import knee_drive
from ..reference_gait import reference_stride
from . import kernel
from .inputs import Batch, SwingInputs, batch
from .results import SwingResult, phase_energies

SMOOTH_COULOMB_VELOCITY_RAD_S = 5e-3


def _law_rows(config: control.ControllerConfiguration, b: Batch, actuator: EctLowGearDrive) -> np.ndarray:
    """One `knee_physics.LAW_DTYPE` row per set: the flexion damping the law holds ((5.7) at the
    knee, or (5.8) sampled at toe-off and held at the motor) and the extension constants."""
    p, w = b.params, b.walking_speed_m_s
    if config.swing_flexion == "baseline":
        flexion = control.baseline_flexion_damping_knee(w, p)
    else:
        flexion = control.optimized_swing_flexion_damping_motor(b.signals.initial_knee_angle_rad, w, p, actuator.drive)
    return kp.law_rows(p, w, flexion)


def simulate_swing(
    inputs: SwingInputs,
    configuration: str,
    device: DeviceProfile,
    params: ControllerParams | Sequence[ControllerParams] = ControllerParams(),
    *,
    coulomb_velocity_scale_rad_s: float = SMOOTH_COULOMB_VELOCITY_RAD_S,
    drive_model: PwmDriveParams | None = None,
) -> SwingResult:
    """Simulate swing flexion and extension for a batch of strides / parameter sets.

    `drive_model` None realises the saturated command exactly (ideal damper, i of
    `drive.current_for_knee_damping`); a `PwmDriveParams` brakes the motor by passive PWM
    (`pwm.knee_drive`: feedforward (3.17)-(3.19) at each sample, duty held, averaged current
    (3.11)/(3.12) in (5.1), supply power (3.24)).  Its motor must be the device's
    (`actuator.EctLowGearDrive`); ParameterError otherwise."""
    config = control.configuration(configuration)
    b = batch(inputs, params)
    actuator = EctLowGearDrive(device.drive, drive_model)
    shape = b.signals.t_s.shape
    out = kernel.outputs_for(shape)
    circuit = None if drive_model is None else knee_drive.circuit_array(drive_model)
    records, codes = (None, None) if drive_model is None else knee_drive.sample_arrays(shape)
    kernel.swing_kernel(
        b.signals,
        _law_rows(config, b, actuator),
        kernel.LawSwitches(config.swing_flexion == "optimized", config.swing_extension == "optimized"),
        actuator.kernel_constants(coulomb_velocity_scale_rad_s),
        kp.leg_constants(device.leg, STANDARD_GRAVITY_M_S2),
        out, circuit, records, codes)
    return _result(config.label, b, out, actuator, records, codes)


def _result(label: str, b: Batch, out: kernel.KernelOutputs, actuator: EctLowGearDrive, records: np.ndarray | None,
            codes: np.ndarray | None) -> SwingResult:
    samples = out.samples
    knee, knee_vel, current = samples[kernel.KNEE], samples[kernel.KNEE_VEL], samples[kernel.CURRENT]
    shape = knee.shape
    extended = out.phase != kernel.PHASE_SWING_FLEXION
    reached_peak = extended.any(axis=1)
    peak_index = np.where(reached_peak, np.argmax(extended, axis=1), shape[1] - 1)
    rows = np.arange(shape[0])
    t = b.signals.t_s
    t_peak = t[rows, peak_index]
    impact = out.impact_velocity_rad_s
    reached_stop = ~np.isnan(impact)
    supply_power = None if records is None else records[knee_drive.SUPPLY_POWER]
    energies = phase_energies(t, knee, knee_vel, current, t_peak, actuator, supply_power)
    pwm = None if codes is None else knee_drive.swing_record(actuator.pwm, records, codes, energies[:, 3], energies[:, 2])
    return SwingResult(
        configuration=label,
        t_s=t,
        thigh_angle_rad=b.signals.thigh_angle_rad,
        knee_angle_rad=knee,
        knee_velocity_rad_s=knee_vel,
        shank_angle_rad=samples[kernel.SHANK],
        shank_velocity_rad_s=samples[kernel.SHANK_VEL],
        motor_current_a=current,
        knee_damping_nms_rad=samples[kernel.DAMPING],
        commanded_damping_nms_rad=samples[kernel.COMMAND],
        saturated=out.saturated,
        phase=out.phase,
        peak_index=peak_index,
        peak_flexion_rad=knee[rows, peak_index],
        t_peak_s=t_peak,
        reached_peak=reached_peak,
        reached_stop=reached_stop,
        terminal_knee_velocity_rad_s=np.where(reached_stop, impact, knee_vel[:, -1]),
        n_saturated=out.saturated.sum(axis=1),
        swing_flexion=PowerIntegrals(*energies[0, :3]),
        swing_extension=PowerIntegrals(*energies[1, :3]),
        swing=PowerIntegrals(*(energies[0, :3] + energies[1, :3])),
        drive_model=actuator.pwm,
        pwm=pwm,
    )


def simulate_swing_reference(
    walking_speed_m_s: float,
    configuration: str,
    device: DeviceProfile | None = None,
    params: ControllerParams = ControllerParams(),
    *,
    sample_rate_hz: float = 1000.0,
    drive_model: PwmDriveParams | None = None,
) -> SwingResult:
    """One swing of (5.4) on the reference gait at a walking speed (a batch of one), with the ideal
    damper or a PWM `drive_model` (see `simulate_swing`)."""
    ref = reference_stride(walking_speed_m_s, sample_rate_hz=sample_rate_hz)
    return simulate_swing(SwingInputs.from_reference(ref), configuration, device or DeviceProfile(), params,
                          drive_model=drive_model)
