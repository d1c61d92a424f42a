"""Reference gait: the shipped fit against Winter's data, the speed mapping and time scaling."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from regenlab_core import reference_gait as rg
from regenlab_core.errors import ParameterError

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / ".." / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="Winter reference data folder ../shared/data is absent")


def _appendix_angles() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with (DATA / "winter2009-appendixA-joint-angles" / "winter_walking_stride.csv").open() as f:
        rows = list(csv.DictReader(f))
    frame = np.array([float(r["frame"]) for r in rows])
    thigh = np.radians([float(r["thigh_deg"]) - 90.0 for r in rows])
    knee = np.radians([float(r["knee_deg"]) for r in rows])
    return (frame - 28.0) / 69.0, thigh, knee


@needs_data
def test_fitted_thigh_and_knee_angle_match_winters_filtered_tables() -> None:
    phase, thigh, knee = _appendix_angles()
    fit = rg.load_fit()
    thigh_err = np.degrees(fit.series["thigh_angle_rad"].evaluate(phase) - thigh)
    knee_err = np.degrees(fit.series["knee_angle_rad"].evaluate(phase) - knee)
    assert np.sqrt(np.mean(thigh_err**2)) < 1.0 and np.abs(thigh_err).max() < 2.5
    assert np.sqrt(np.mean(knee_err**2)) < 1.5 and np.abs(knee_err).max() < 3.0


@needs_data
def test_shipped_fit_is_what_the_tool_makes_from_the_data() -> None:
    spec = importlib.util.spec_from_file_location("fit_reference_gait", REPO / "tools" / "fit_reference_gait.py")
    assert spec is not None and spec.loader is not None
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    rebuilt = json.loads(json.dumps(tool.build_fit(DATA)))
    shipped = json.loads((REPO / "worker" / "regenlab_core" / "data" / "reference_gait_fit.json").read_text())
    # least squares rounds differently on different CPUs' vector units: equal to 1e-12, not bit for bit
    assert rebuilt == _approx_tree(shipped)


def _approx_tree(value: object) -> object:
    """`value` with every float replaced by pytest.approx(rel=1e-12, abs=1e-15), recursively."""
    if isinstance(value, dict):
        return {key: _approx_tree(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_approx_tree(item) for item in value]
    if isinstance(value, float):
        return pytest.approx(value, rel=1e-12, abs=1e-15)
    return value


def test_stride_time_mapping_passes_through_the_documented_anchors() -> None:
    assert rg.stride_duration_s(1.325) == pytest.approx(1.14286, abs=1e-5)
    assert rg.stride_duration_s(1.43) == pytest.approx(69 / 69.9, abs=1e-9)
    # stride length ∝ √w below the natural anchor: T ∝ w^(-1/2)
    assert rg.stride_duration_s(0.8) / rg.stride_duration_s(1.0) == pytest.approx((1.0 / 0.8) ** 0.5, rel=1e-12)
    speeds = np.linspace(0.6, 1.6, 41)
    durations = np.array([rg.stride_duration_s(w) for w in speeds])
    assert np.all(np.diff(durations) < 0)


@pytest.mark.parametrize("speed", [0.5, 1.7])
def test_speed_outside_range_is_rejected(speed: float) -> None:
    with pytest.raises(ParameterError):
        rg.reference_stride(speed)


def test_stride_is_periodic_and_velocities_are_derivatives_of_angles() -> None:
    ref = rg.reference_stride(1.0)
    assert ref.t_s[0] == 0.0 and ref.t_s[-1] == pytest.approx(ref.stride_duration_s)
    for signal in (ref.thigh_angle_rad, ref.knee_angle_rad, ref.knee_accel_x_m_s2, ref.thigh_velocity_rad_s):
        assert signal[0] == pytest.approx(signal[-1], abs=1e-9)
    dt = ref.t_s[1] - ref.t_s[0]
    for angle, velocity in ((ref.thigh_angle_rad, ref.thigh_velocity_rad_s), (ref.knee_angle_rad, ref.knee_velocity_rad_s)):
        fd = np.gradient(angle, dt)[1:-1]
        assert np.max(np.abs(fd - velocity[1:-1])) < 1e-3 * np.max(np.abs(velocity))
    assert 0.55 * ref.stride_duration_s <= ref.toe_off_s <= 0.68 * ref.stride_duration_s


def test_knee_acceleration_scales_with_inverse_square_stride_time_at_equal_shape() -> None:
    # Above 1.43 m/s the stride time is shorter than fast cadence, so the shape is held: pure time scaling.
    n = 801
    a, b = (rg.reference_stride(w, sample_rate_hz=(n - 1) / rg.stride_duration_s(w)) for w in (1.45, 1.6))
    ratio = (b.stride_duration_s / a.stride_duration_s) ** 2
    np.testing.assert_allclose(a.knee_accel_x_m_s2, b.knee_accel_x_m_s2 * ratio, atol=1e-9)
    np.testing.assert_allclose(a.knee_accel_y_m_s2, b.knee_accel_y_m_s2 * ratio, atol=1e-9)
    np.testing.assert_allclose(a.thigh_angle_rad, b.thigh_angle_rad, atol=1e-12)


def test_knee_acceleration_is_the_second_derivative_of_a_periodic_position() -> None:
    # A periodic knee position has zero mean acceleration and zero mean velocity change over a stride.
    ref = rg.reference_stride(1.1)
    assert abs(np.trapezoid(ref.knee_accel_x_m_s2, ref.t_s)) < 1e-9
    assert abs(np.trapezoid(ref.knee_accel_y_m_s2, ref.t_s)) < 1e-9
    assert 5.0 < np.max(np.abs(ref.knee_accel_y_m_s2)) < 30.0  # walking: of order g, not noise
