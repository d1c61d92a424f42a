"""The demo trial through its log file (generate -> MCAP -> read -> analyse, whole strides): every
stride of the protocol of section 5.4.1 is analysed, and the file gives the fidelity report's demo
figures (`regenlab_core.fidelity`, computed in memory; their bands against the dissertation are
tests/core/test_fidelity.py's).

Regeneration is the negative of the motor electrical energy E_E (5.3) (power is positive from the
battery towards the joint).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from regenlab_core.analysis import TrialAnalysis, analyze
from regenlab_core.fidelity import FIGURE_IDS, FidelityReport, fidelity_report
from regenlab_core.logio import McapLayout, read_trial, write_mcap
from regenlab_core.strides import StrideRecord
from regenlab_core.synthetic import SyntheticTrial, TrialSpec, generate_trial
from regenlab_schema import ControllerParams, DeviceProfile

SPEEDS = (0.8, 1.0, 1.2)
CONTROLLERS = ("baseline", "optimized_swing", "optimized_stance_swing")
#: The report's demo trial (fidelity.DEMO_*), the default (calibrated) profile and parameters.
SPEC = TrialSpec(speeds_m_s=SPEEDS, strides_per_speed=45, switch_every=15, seed=1)


@cache
def _analysis(directory: Path) -> tuple[SyntheticTrial, TrialAnalysis]:
    trial = generate_trial(SPEC, DeviceProfile(), ControllerParams())
    path = directory / "demo.mcap"
    write_mcap(path, trial.samples, McapLayout())
    return trial, analyze(read_trial(path))


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[SyntheticTrial, TrialAnalysis]:
    return _analysis(tmp_path_factory.mktemp("demo"))


@pytest.fixture(scope="module")
def groups(demo: tuple[SyntheticTrial, TrialAnalysis]) -> dict[tuple[float, str], list[StrideRecord]]:
    _, result = demo
    out: dict[tuple[float, str], list[StrideRecord]] = {}
    for stride in result.strides:
        assert not stride.flags
        nominal = min(SPEEDS, key=lambda speed: abs(speed - stride.walking_speed_m_s))
        out.setdefault((nominal, stride.controller), []).append(stride)
    return out


@pytest.fixture(scope="module")
def report() -> FidelityReport:
    return fidelity_report(only=[figure_id for figure_id in FIGURE_IDS if ".demo." in figure_id])


def _mean(strides: list[StrideRecord], value) -> float:
    return float(np.mean([value(stride) for stride in strides]))


def _regeneration_j(stride: StrideRecord, phase: str | None = None) -> float:
    return -(stride.electrical_j if phase is None else stride.phases[phase].electrical_j)


def test_every_stride_of_the_protocol_is_analysed(demo, groups) -> None:
    trial, result = demo
    assert len(result.strides) == len(trial.truth) == 135
    assert sorted(groups) == sorted((speed, controller) for speed in SPEEDS for controller in CONTROLLERS)
    assert all(len(strides) == 15 for strides in groups.values())


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("controller", ["baseline", "optimized_swing"])
def test_the_log_file_gives_the_reports_figures(groups, report: FidelityReport, speed: float, controller: str) -> None:
    """The report's per-stride means, recomputed from the MCAP file's analysis (whole strides)."""
    strides, tag = groups[speed, controller], f"{controller}@{speed:.1f}"
    from_file = {
        "reverse_drive": _mean(strides, lambda s: s.motor_mech_j / s.joint_mech_j),
        "regen_efficiency": _mean(strides, lambda s: s.electrical_j / s.joint_mech_j),
        "regeneration": _mean(strides, _regeneration_j),
        "extension_regeneration": _mean(strides, lambda s: _regeneration_j(s, "swing_extension")),
        "extension_largest": _mean(strides, lambda s: _regeneration_j(s, "swing_extension") - max(
            _regeneration_j(s, "stance_flexion"), _regeneration_j(s, "swing_flexion"))),
        "clutch": _mean(strides, lambda s: s.clutch_j),
    }
    for name, value in from_file.items():
        row = report.row(f"ch5.demo.{name}.{tag}")
        assert row.inputs["strides"] == len(strides)
        assert value == pytest.approx(row.value, rel=1e-9, abs=1e-12), name


def test_the_carrier_clutch_figure_is_the_logged_currents(demo, report: FidelityReport) -> None:
    """Section 5.6's carrier-over-ring ratio from the log's clutch currents and battery voltage."""
    trial, _ = demo
    samples = trial.samples
    energy = {name: np.trapezoid(samples["battery_voltage_v"] * samples[name], samples.t_s)
              for name in ("clutch_carrier_current_a", "clutch_ring_current_a")}
    ratio = energy["clutch_carrier_current_a"] / energy["clutch_ring_current_a"]
    assert ratio == pytest.approx(report.row("ch5.demo.carrier_over_ring").value, rel=1e-12)
    assert report.row("ch5.demo.carrier_over_ring").ok


def test_the_stance_law_raises_the_carrier_clutchs_draw(groups) -> None:
    """Section 5.4.4: the stance-optimised configuration's higher stance-flexion motor current raises the
    carrier clutch's draw, which is why its extra regeneration is not seen at the battery."""
    for speed in SPEEDS:
        swing, stance = groups[speed, "optimized_swing"], groups[speed, "optimized_stance_swing"]
        assert _mean(stance, _regeneration_j) > _mean(swing, _regeneration_j), speed
        assert _mean(stance, lambda s: s.clutch_j) > _mean(swing, lambda s: s.clutch_j), speed


def test_embedded_energy_is_1_2_watts_times_the_stride(demo) -> None:
    """Section 5.4.4: the embedded system and sensors draw about 1.2 W continuously."""
    trial, result = demo
    assert trial.samples.device.drive.embedded_power_w == 1.2
    for stride, truth in zip(result.strides, trial.truth, strict=True):
        assert stride.embedded_j == pytest.approx(1.2 * stride.duration_s, rel=1e-12)
        assert stride.embedded_j == pytest.approx(truth.embedded_j, abs=1.2 * 0.004)  # heel strikes within 2 samples


@pytest.mark.parametrize("speed", SPEEDS)
def test_swing_extension_outregenerates_swing_flexion_everywhere(groups, speed: float) -> None:
    for controller in CONTROLLERS:
        strides = groups[speed, controller]
        assert _mean(strides, lambda s: _regeneration_j(s, "swing_extension")) > \
            _mean(strides, lambda s: _regeneration_j(s, "swing_flexion"))
