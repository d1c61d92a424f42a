"""Summary of one damping-emulation run (section 4.3.3, Figs 4.4–4.5): amplitudes against the
ideal damper (4.9), divergence, saturation and the energy leak into the mechanism."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .damping_emulation import DampingRig, EmulationRun, ideal_damper_velocity_amplitude


@dataclass(frozen=True)
class EmulationSummary:
    """Figures of one run.

    Peaks are max |q̇| over one forcing period [rad/s]: the last period before the B step
    (None without a step) and the last simulated period; the ideal values are the steady-state
    amplitudes of (4.9) at the B commanded then.  saturated_fraction is the share of samples
    with the bridge duty at its upper limit (|u| = 1 conventional, u = 1 passive).
    active_energy_j ∫max(τ_M·q̇, 0) dt [J] is the energy the motor delivered into the mechanism
    in the active quadrants; net_motor_energy_j ∫τ_M·q̇ dt [J] (negative = absorbed);
    active_time_fraction the share of samples with τ_M·q̇ > 0; max_magnetic_energy_j the
    largest ½·L·i² reached [J]; supply_energy_j ∫v_M·i dt [J] (negative = regenerated).
    """

    scheme: str
    peak_velocity_before_step_rad_s: float | None
    peak_velocity_final_rad_s: float
    ideal_peak_velocity_before_step_rad_s: float | None
    ideal_peak_velocity_final_rad_s: float
    diverged: bool
    diverged_at_s: float | None
    saturated: bool
    saturated_fraction: float
    active_energy_j: float
    net_motor_energy_j: float
    active_time_fraction: float
    max_magnetic_energy_j: float
    supply_energy_j: float

    @property
    def final_amplitude_ratio(self) -> float:
        """Final peak velocity over the ideal damper's amplitude (4.9) [1]."""
        ideal = self.ideal_peak_velocity_final_rad_s
        return self.peak_velocity_final_rad_s / ideal if ideal > 0 else math.inf


def _peak(run: EmulationRun, start_s: float, end_s: float) -> float:
    window = (run.time_s >= start_s) & (run.time_s <= end_s)
    return float(np.abs(run.velocity_rad_s[window]).max()) if window.any() else math.nan


def summarize_run(run: EmulationRun, rig: DampingRig) -> EmulationSummary:
    """Figures of a run against the ideal damper (4.9), Figs 4.4–4.5 and section 4.3.3."""
    scenario = run.scenario
    period = 1.0 / scenario.frequency_hz
    step_s = scenario.step_time_s
    if step_s is not None and step_s >= scenario.duration_s:
        step_s = None
    before = None if step_s is None else _peak(run, step_s - period, step_s)
    end = float(run.time_s[-1])
    final_damping = float(run.damping_nms_rad[-1])

    def ideal(damping: float) -> float:
        return ideal_damper_velocity_amplitude(damping, rig, scenario.torque_amplitude_nm, scenario.frequency_hz)

    at_limit = np.abs(run.duty) >= 1.0
    return EmulationSummary(
        scheme=run.scheme,
        peak_velocity_before_step_rad_s=before,
        peak_velocity_final_rad_s=_peak(run, end - period, end),
        ideal_peak_velocity_before_step_rad_s=None if step_s is None else ideal(scenario.damping_nms_rad),
        ideal_peak_velocity_final_rad_s=ideal(final_damping),
        diverged=run.diverged,
        diverged_at_s=run.diverged_at_s,
        saturated=bool(at_limit.any()),
        saturated_fraction=float(at_limit.mean()),
        active_energy_j=float(run.active_energy_j[-1]),
        net_motor_energy_j=float(run.motor_energy_j[-1]),
        active_time_fraction=float(np.mean(run.motor_power_w > 0.0)),
        max_magnetic_energy_j=float(run.magnetic_energy_j.max()),
        supply_energy_j=float(run.supply_energy_j[-1]),
    )
