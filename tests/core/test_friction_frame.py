"""Table 5.2's friction in the frame it was measured in (the lead screw below the 5.4:1 low-gear
stage, section 5.2.1): the lead-screw reading reproduces the dissertation's measured swing figures
(section 5.4.4) on the swing model of the default profile, where the literal knee reading
(`friction_frame: "knee"`) converts about 90 % of the knee's energy into motor work."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from regenlab_core import drive as drive_model
from regenlab_core.simulate import SwingResult, simulate_swing_reference
from regenlab_schema import ControllerParams, DeviceProfile, DriveParams, LegParams

SPEEDS = (0.8, 1.0, 1.2)
# The defaults: Table 5.2 on the lead screw; the leg's I and l and the baseline extension ramp are
# not given by the dissertation: these let both controllers reach full extension with that friction
# (README)
CALIBRATED = DeviceProfile()
CALIBRATED_RAMP = ControllerParams()
# Table 5.2 read literally at the knee, everything else as the default
LITERAL = DeviceProfile(drive=DriveParams(friction_frame="knee"))


def test_the_defaults_are_the_calibrated_reading() -> None:
    assert CALIBRATED.drive.friction_frame == "lead_screw" and CALIBRATED.drive.low_gear_stage_ratio == 5.4
    assert (CALIBRATED.leg.inertia_about_knee_kg_m2, CALIBRATED.leg.com_distance_m) == (0.30, 0.30)
    assert CALIBRATED.leg.inertia_about_knee_kg_m2 >= CALIBRATED.leg.shank_foot_mass_kg * CALIBRATED.leg.com_distance_m**2
    assert CALIBRATED_RAMP.baseline_extension_onset_knee_angle_rad == pytest.approx(math.radians(25.0), rel=1e-15)
    assert (CALIBRATED_RAMP.baseline_extension_time_constant_s,
            CALIBRATED_RAMP.baseline_extension_terminal_damping_nms_rad) == (0.02, 1.1)
    assert LegParams() == CALIBRATED.leg and DriveParams().friction_reflection == (0.0, 1.0 / 5.4)



@lru_cache(maxsize=None)
def _run(speed: float, configuration: str, literal: bool = False) -> SwingResult:
    if literal:
        return simulate_swing_reference(speed, configuration, LITERAL)
    return simulate_swing_reference(speed, configuration, CALIBRATED, CALIBRATED_RAMP)


def _ratio(r: SwingResult, field: str) -> float:
    return float(np.asarray(getattr(r.swing, field))[0] / np.asarray(r.swing.joint_mech_j)[0])


def test_lead_screw_friction_reaches_the_knee_scaled_by_n_over_the_stage_ratio() -> None:
    knee = np.radians([0.0, 30.0, 60.0])
    n = drive_model.transmission_ratio(knee, CALIBRATED.drive)
    r = n / 5.4
    velocity, current = 2.0, -1.5
    screw = drive_model.friction_torque(knee, velocity, current, CALIBRATED.drive)
    literal = drive_model.friction_torque(knee, velocity, current, LITERAL.drive)
    d = CALIBRATED.drive
    np.testing.assert_allclose(screw, -r**2 * d.viscous_friction_nms_rad * velocity
                               - r * (d.coulomb_friction_nm + d.friction_current_sensitivity_nm_per_a * 1.5), rtol=1e-14)
    np.testing.assert_allclose(literal, -d.viscous_friction_nms_rad * velocity
                               - (d.coulomb_friction_nm + d.friction_current_sensitivity_nm_per_a * 1.5), rtol=1e-14)
    assert np.all((r > 9.0) & (r < 13.0))  # n ≈ 54-66 in low gear: the screw turns about ten times faster than the knee


@pytest.mark.parametrize("speed", SPEEDS)
def test_reverse_drive_efficiency_is_the_measured_30_to_40_percent(speed: float) -> None:
    """Section 5.4.4: about two thirds of the mechanical energy is dissipated by drive friction."""
    for configuration in ("baseline", "optimized_swing"):
        assert 0.28 <= _ratio(_run(speed, configuration), "motor_mech_j") <= 0.42
    assert _ratio(_run(speed, "baseline", literal=True), "motor_mech_j") > 0.85  # Table 5.2 read at the knee


@pytest.mark.parametrize("speed", SPEEDS)
def test_regeneration_efficiency_baseline_and_optimised(speed: float) -> None:
    baseline, optimised = _ratio(_run(speed, "baseline"), "electrical_j"), _ratio(_run(speed, "optimized_swing"), "electrical_j")
    assert 0.07 <= baseline <= 0.17
    assert 0.16 <= optimised <= 0.26
    assert optimised - baseline >= 0.04


@pytest.mark.parametrize("speed", SPEEDS)
def test_swing_extension_regeneration_and_kinematics(speed: float) -> None:
    for configuration, band in (("baseline", (0.25, 0.8)), ("optimized_swing", (0.8, 1.8))):
        r = _run(speed, configuration)
        regenerated = -float(np.asarray(r.swing_extension.electrical_j)[0])
        assert band[0] <= regenerated <= band[1], (configuration, regenerated)
        assert 55.0 <= math.degrees(r.peak_flexion_rad[0]) <= 70.0
        assert math.degrees(r.terminal_knee_angle_rad[0]) <= 5.0  # the leg reaches full extension
        assert int(r.n_saturated[0]) == 0 or configuration == "optimized_swing"
    baseline = _run(speed, "baseline")
    assert bool(baseline.reached_stop[0])
    assert 30.0 <= -math.degrees(baseline.terminal_knee_velocity_rad_s[0]) <= 250.0


def test_a_layout_2_profile_without_the_field_keeps_the_literal_reading() -> None:
    stored = DeviceProfile.model_validate({"schema_version": 2, "drive": {"coulomb_friction_nm": 0.05}})
    assert stored.drive.friction_frame == "knee" and stored.drive.friction_reflection == (1.0, 0.0)
    current = DeviceProfile.model_validate({"schema_version": 3, "drive": {"coulomb_friction_nm": 0.05}})
    assert current.drive.friction_frame == "lead_screw" and current.drive.friction_reflection == (0.0, 1.0 / 5.4)


def test_simulate_json_reports_the_terminal_knee_angle() -> None:
    from regenlab_core.report import simulation_to_dict

    r = _run(1.0, "baseline")
    row = simulation_to_dict(1.0, "baseline", r)
    assert row["terminal_knee_angle_rad"] == float(r.knee_angle_rad[0, -1])
    assert row["terminal_knee_angle_rad"] == 0.0 and bool(r.reached_stop[0])  # locked at the extension stop
