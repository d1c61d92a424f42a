"""Plane fit + lookup-table feedforward of section 4.4.2, (4.15): physical plane coefficients,
table cells against the exact inverse, the error report on a fresh grid, JSON and C export."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import orjson
import pytest

from regenlab_core.errors import ParameterError
from regenlab_core.pwm.averaged import Regime, max_speed_rad_s, operating_points, regime_boundary_duty
from regenlab_core.pwm.inversion import reference_inverse
from regenlab_core.pwm.lookup import (
    DUTY_SCALE,
    FeedforwardTable,
    TableAxes,
    build_table,
    feedforward_error,
    fit_continuous_plane,
    lookup,
    quantised_duty,
    query_grid,
    table_from_dict,
    table_to_dict,
    to_c_header,
)
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams

PRESETS = list(PWM_DRIVE_PRESETS.values())
IDS = list(PWM_DRIVE_PRESETS)


@pytest.fixture(scope="module", params=IDS)
def table(request: pytest.FixtureRequest) -> FeedforwardTable:
    return build_table(PWM_DRIVE_PRESETS[request.param])


def test_default_axes_are_the_dissertations_resolution() -> None:
    # section 4.4.2: 5 mA between 0 and 2 A, about 9 rad/s between 0 and 1200 rad/s
    axes = TableAxes()
    assert (axes.n_current, axes.n_velocity) == (400, 130)
    assert axes.current_step_a == pytest.approx(2.0 / 399)
    assert axes.velocity_step_rad_s == pytest.approx(1200.0 / 129)
    assert round(axes.current_step_a * 1000) == 5 and round(axes.velocity_step_rad_s) == 9


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_plane_has_the_averaged_converter_coefficients(params: PwmDriveParams) -> None:
    # ideal averaged converter in the continuous regime: i ≈ (kω − (1 − u)(v_E + 2v_D))/R,
    # so α1 > 0, α2 > 0, α2/α1 ≈ k/(v_E + 2v_D) = 1/ω_MAX (3.16) and α3 ≈ −α1
    for current_max in (None, 4.0):
        plane = fit_continuous_plane(params, plane_current_max_a=current_max)
        assert plane.alpha1_a > 0.0 and plane.alpha2_a_s_per_rad > 0.0 and plane.alpha3_a < 0.0
        assert plane.alpha2_a_s_per_rad / plane.alpha1_a == pytest.approx(1.0 / max_speed_rad_s(params), rel=0.1)
        assert plane.alpha3_a / plane.alpha1_a == pytest.approx(-1.0, rel=0.05)


def test_plane_duty_is_equation_4_15_saturated() -> None:
    plane = fit_continuous_plane(PWM_DRIVE_PRESETS["table4.1"])
    current, omega = 1.3, 800.0
    expected = (current - plane.alpha2_a_s_per_rad * omega - plane.alpha3_a) / plane.alpha1_a
    assert plane.duty(current, omega) == pytest.approx(expected, rel=1e-15)
    assert plane.duty(1e3, 10.0) == 1.0 and plane.duty(0.0, 0.99 * max_speed_rad_s(PWM_DRIVE_PRESETS["table4.1"])) >= 0.0


def _cells(table: FeedforwardTable) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(table.axes.currents_a(), table.axes.velocities_rad_s(), indexing="ij")


def test_valid_cells_are_the_discontinuous_inverse_and_minus_one_means_continuous(table: FeedforwardTable) -> None:
    params = table.params
    current, omega = _cells(table)
    speed = np.maximum(omega, 1e-6)
    exact = reference_inverse(params.torque_constant_nm_per_a * current / speed, speed, params)
    boundary = np.broadcast_to(regime_boundary_duty(table.axes.velocities_rad_s(), params), current.shape)
    valid = table.duty >= 0.0
    assert valid.any() and (~valid).any()
    # a stored duty is the exact inverse, to the int16 quantisation, and not above the threshold
    assert np.max(np.abs(table.duty[valid] - exact[valid])) <= 0.5 / DUTY_SCALE + 1e-9
    assert np.all(exact[valid] <= boundary[valid] + 1e-9)
    reached = operating_points(table.duty[valid], speed[valid], params)
    assert np.all(reached.regime[exact[valid] < boundary[valid] - 1e-6] != Regime.CONTINUOUS)
    # a −1 cell needs the continuous regime (exact inverse at or past the threshold) or is unreachable
    minus_one = ~valid
    bounds = operating_points(np.array([[0.0], [1.0]]), speed[minus_one][None, :], params).avg_current_a
    reachable = (bounds[0] <= current[minus_one]) & (current[minus_one] <= bounds[1])
    assert np.all(exact[minus_one][reachable] >= boundary[minus_one][reachable] - 1e-9)
    regimes = operating_points(exact[minus_one][reachable], speed[minus_one][reachable], params).regime
    assert np.all(regimes == Regime.CONTINUOUS)


def test_no_discontinuous_cells_at_or_above_max_speed() -> None:
    # the discontinuous regime ends at ω_MAX (3.16): a table reaching past it has only −1 there
    params = PWM_DRIVE_PRESETS["table4.1"]
    table = build_table(params, TableAxes(velocity_max_rad_s=1500.0, n_velocity=60), report_density=0)
    above = table.axes.velocities_rad_s() >= max_speed_rad_s(params)
    assert above.any() and np.all(table.duty[:, above] == -1.0)


def test_lookup_reproduces_the_model_within_its_reported_error_on_a_fresh_grid(table: FeedforwardTable) -> None:
    report = table.report
    assert report is not None and report.table.points > 0 and report.plane.points > 0
    current, omega = query_grid(table.axes, 4, offset=0.37)
    fresh = feedforward_error(table, current, omega)
    for measured, stated in ((fresh.table, report.table), (fresh.plane, report.plane)):
        # the report is a maximum sampled on a 3x grid; a differently placed grid may exceed it slightly
        assert measured.max_abs_current_error_a <= 1.25 * stated.max_abs_current_error_a
        assert measured.rms_current_error_a <= 1.25 * stated.rms_current_error_a
        assert measured.max_abs_damping_error_nms_rad <= 1.25 * stated.max_abs_damping_error_nms_rad
    # the table cells are far more accurate than the plane in the discontinuous regime
    assert report.table.rms_current_error_a < 0.1 * report.plane.rms_current_error_a


def test_random_points_stay_within_the_report(table: FeedforwardTable) -> None:
    rng = np.random.default_rng(11)
    current = rng.uniform(0.0, table.axes.current_max_a, 20000)
    omega = rng.uniform(1.0, table.axes.velocity_max_rad_s, 20000)
    fresh = feedforward_error(table, current, omega)
    assert fresh.table.max_abs_current_error_a <= 1.25 * table.report.table.max_abs_current_error_a
    assert fresh.plane.max_abs_current_error_a <= 1.25 * table.report.plane.max_abs_current_error_a


def test_lookup_at_a_cell_returns_the_cell_and_outside_uses_the_plane(table: FeedforwardTable) -> None:
    currents, velocities = table.axes.currents_a(), table.axes.velocities_rad_s()
    rows, cols = np.nonzero(table.duty >= 0.0)
    pick = slice(None, None, max(rows.size // 200, 1))
    np.testing.assert_allclose(lookup(table, currents[rows[pick]], velocities[cols[pick]]),
                               table.duty[rows[pick], cols[pick]], atol=1e-12)
    outside_current = np.array([table.axes.current_max_a * 1.5, 3.0])
    outside_speed = np.array([300.0, table.axes.velocity_max_rad_s * 1.1])
    np.testing.assert_array_equal(lookup(table, outside_current, outside_speed),
                                  table.plane.duty(outside_current, outside_speed))
    rows, cols = np.nonzero(table.duty < 0.0)
    inner = (rows < table.axes.n_current - 1) & (cols < table.axes.n_velocity - 1)
    # a query surrounded by −1 cells uses the plane
    surrounded = inner & (table.duty[np.minimum(rows + 1, table.axes.n_current - 1), cols] < 0) \
        & (table.duty[rows, np.minimum(cols + 1, table.axes.n_velocity - 1)] < 0) \
        & (table.duty[np.minimum(rows + 1, table.axes.n_current - 1), np.minimum(cols + 1, table.axes.n_velocity - 1)] < 0)
    r, c = rows[surrounded][:50], cols[surrounded][:50]
    i_mid = currents[r] + 0.5 * table.axes.current_step_a
    w_mid = velocities[c] + 0.5 * table.axes.velocity_step_rad_s
    np.testing.assert_array_equal(lookup(table, i_mid, w_mid), table.plane.duty(i_mid, w_mid))


def test_lookup_uses_magnitudes(table: FeedforwardTable) -> None:
    current, omega = np.array([0.3, 1.1, 2.5]), np.array([150.0, 640.0, 900.0])
    np.testing.assert_array_equal(lookup(table, -current, -omega), lookup(table, current, omega))


def test_json_round_trip_keeps_the_lookup(tmp_path: Path) -> None:
    table = build_table(PWM_DRIVE_PRESETS["table4.1"], TableAxes(n_current=80, n_velocity=40))
    path = tmp_path / "table.json"
    path.write_bytes(orjson.dumps(table_to_dict(table)))
    data = orjson.loads(path.read_bytes())
    assert data["units"]["current"] == "A" and data["use_plane_sentinel"] == -1
    assert data["params"]["name"] == "table4.1" and len(data["duty"]) == 80 and len(data["duty"][0]) == 40
    loaded = table_from_dict(data)
    rng = np.random.default_rng(3)
    current, omega = rng.uniform(0, 2.2, 500), rng.uniform(0, 1300, 500)
    np.testing.assert_allclose(lookup(loaded, current, omega), lookup(table, current, omega), atol=1e-12)
    assert loaded.report == table.report
    np.testing.assert_array_equal(quantised_duty(loaded), quantised_duty(table))


def test_table_from_dict_rejects_other_formats() -> None:
    with pytest.raises(ParameterError) as caught:
        table_from_dict({"format": "something else"})
    assert caught.value.parameter == "format"


def test_c_header_compiles_and_matches_python(tmp_path: Path) -> None:
    table = build_table(PWM_DRIVE_PRESETS["table4.1"])
    (tmp_path / "regenlab_ff.h").write_text(to_c_header(table), encoding="utf-8")
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "regenlab_ff.h"\n'
        "int main(void) { double i, w;\n"
        '  while (scanf("%lf %lf", &i, &w) == 2) printf("%.9g\\n", regenlab_ff_duty((float)i, (float)w));\n'
        "  return 0; }\n", encoding="utf-8")
    program = tmp_path / "main"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1", "-o", str(program),
                    str(tmp_path / "main.c"), "-lm"], check=True, capture_output=True, timeout=60)
    rng = np.random.default_rng(5)
    current, omega = rng.uniform(-0.3, 2.6, 400), rng.uniform(-60.0, 1400.0, 400)
    feed = "\n".join(f"{float(a)!r} {float(b)!r}" for a, b in zip(current, omega))
    done = subprocess.run([str(program)], input=feed, capture_output=True, text=True, check=True, timeout=30)
    from_c = np.array(done.stdout.split(), dtype=float)
    # float32 arithmetic in C against float64 in Python
    np.testing.assert_allclose(from_c, lookup(table, current, omega), atol=2e-5)


def test_c_header_states_sentinel_and_axes() -> None:
    table = build_table(PWM_DRIVE_PRESETS["table3.2"], TableAxes(n_current=10, n_velocity=8), report_density=0)
    header = to_c_header(table, prefix="knee_ff")
    assert "#define KNEE_FF_USE_PLANE (-1)" in header and "#define KNEE_FF_N_CURRENT 10" in header
    assert "static const int16_t KNEE_FF_DUTY[KNEE_FF_N_CURRENT][KNEE_FF_N_VELOCITY]" in header
    assert "static inline float knee_ff_duty(float i_ref_a, float omega_rad_s)" in header
    with pytest.raises(ParameterError):
        to_c_header(table, prefix="not an identifier")


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"n_current": 1}, "n_current"), ({"n_velocity": 5000}, "n_velocity"),
     ({"current_max_a": -1.0}, "current_max_a"), ({"velocity_max_rad_s": 0.0}, "velocity_max_rad_s")],
)
def test_bad_axes_name_the_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ParameterError) as caught:
        TableAxes(**kwargs)
    assert caught.value.parameter == name
