"""Plain-text and JSON renderings of analysis and simulation results for the CLI."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def _fmt(value: float | None, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def stride_table(result: Any) -> str:
    """One line per stride: timing, speed, peak flexion and energies [J]; then warnings."""
    header = (
        f"{'#':>4} {'t0 [s]':>8} {'dur [s]':>7} {'w [m/s]':>7} {'peak [deg]':>10} {'controller':<22}"
        f"{'E_K [J]':>8} {'E_M [J]':>8} {'E_E [J]':>8} {'E_bat [J]':>9} {'eta_reg':>7}  flags"
    )
    lines = [header]
    for stride in result.strides:
        lines.append(
            f"{stride.index:>4} {stride.t_start_s:>8.2f} {stride.duration_s:>7.3f} {_fmt(stride.walking_speed_m_s, 2):>7} "
            f"{math.degrees(stride.peak_flexion_rad):>10.1f} {stride.controller:<22}"
            f"{stride.joint_mech_j:>8.3f} {stride.motor_mech_j:>8.3f} {stride.electrical_j:>8.3f} "
            f"{stride.battery_j:>9.3f} {_fmt(stride.regen_efficiency):>7}  {','.join(stride.flags)}"
        )
    lines.append(f"{len(result.strides)} strides")
    lines.extend(f"warning: {warning}" for warning in result.warnings)
    return "\n".join(lines) + "\n"


def _supply_fields(energy: Any) -> dict[str, float | None]:
    """E_supply and the losses of one phase of a PWM drive run (None for the ideal damper)."""
    if energy is None:
        return {"supply_j": None, "losses_j": None}
    return {"supply_j": float(np.ravel(energy.supply_j)[0]), "losses_j": float(np.ravel(energy.losses_j)[0])}


def simulation_to_dict(speed_m_s: float, configuration: str, result: Any) -> dict[str, Any]:
    """JSON-ready summary of one simulated swing (the first set of a batch result).

    With a PWM drive model, `supply_j` is the energy into the supply (3.24) (negative =
    regeneration), `losses_j` = supply_j − electrical_j ≥ 0 and `n_unachievable` the samples
    beyond the passive limits; they are None with the ideal damper."""

    def first(value: Any) -> float:
        return float(np.ravel(value)[0])

    flexion, extension = result.swing_flexion, result.swing_extension
    joint = first(result.swing.joint_mech_j)
    pwm = result.pwm
    return {
        "walking_speed_m_s": speed_m_s,
        "configuration": configuration,
        "drive": "ideal" if pwm is None else pwm.drive.name,
        "peak_flexion_rad": first(result.peak_flexion_rad),
        "terminal_knee_velocity_rad_s": first(result.terminal_knee_velocity_rad_s),
        "terminal_knee_angle_rad": first(result.terminal_knee_angle_rad),
        "n_saturated": int(first(result.n_saturated)),
        "n_unachievable": None if pwm is None else int(first(pwm.n_unachievable)),
        "phases": {
            name: {
                "joint_mech_j": first(phase.joint_mech_j),
                "motor_mech_j": first(phase.motor_mech_j),
                "electrical_j": first(phase.electrical_j),
                **_supply_fields(None if pwm is None else getattr(pwm, name)),
            }
            for name, phase in (("swing_flexion", flexion), ("swing_extension", extension))
        },
        "joint_mech_j": joint,
        "electrical_j": first(result.swing.electrical_j),
        **_supply_fields(None if pwm is None else pwm.swing),
        "regen_efficiency": first(result.regeneration_efficiency) if joint < 0 else None,
    }


def friction_line(device: Any) -> str:
    """Which reading of Table 5.2 and which leg a simulation used, for the top of its table."""
    drive, leg = device.drive, device.leg
    where = (f"on the lead screw (n(θ)/{drive.low_gear_stage_ratio:g} to the knee)" if drive.friction_frame == "lead_screw"
             else "literally at the knee")
    return (f"Table 5.2 friction {where}, friction_frame {drive.friction_frame!r}; leg m = {leg.shank_foot_mass_kg:g} kg, "
            f"I = {leg.inertia_about_knee_kg_m2:g} kg·m², l = {leg.com_distance_m:g} m\n")


def simulation_table(rows: list[dict[str, Any]]) -> str:
    """One line per simulated swing: peak flexion, terminal velocity, energies [J] (with a PWM
    drive also the energy into the supply and the losses), saturations and unachievable samples."""
    header = (
        f"{'w [m/s]':>7} {'configuration':<24}{'drive':<10}{'peak [deg]':>10} {'v_end [deg/s]':>13} "
        f"{'E_K [J]':>8} {'E_E [J]':>8} {'E_sup [J]':>9} {'loss [J]':>8} {'eta_reg':>7} {'sat':>5} {'unach':>5}"
    )
    lines = [header]
    for row in rows:
        unachievable = "-" if row["n_unachievable"] is None else str(row["n_unachievable"])
        lines.append(
            f"{row['walking_speed_m_s']:>7.2f} {row['configuration']:<24}{row['drive']:<10}"
            f"{math.degrees(row['peak_flexion_rad']):>10.1f} "
            f"{math.degrees(row['terminal_knee_velocity_rad_s']):>13.1f} {row['joint_mech_j']:>8.3f} "
            f"{row['electrical_j']:>8.3f} {_fmt(row['supply_j']):>9} {_fmt(row['losses_j']):>8} "
            f"{_fmt(row['regen_efficiency']):>7} {row['n_saturated']:>5} {unachievable:>5}"
        )
    return "\n".join(lines) + "\n"


def _group_line(name: str, group: dict[str, Any]) -> str:
    definition = group["definition"]
    controller = definition["controller"] or "every controller"
    trials = ", ".join(trial["name"] for trial in definition["trials"])
    flags = ", ".join(f"{flag} {count}" for flag, count in group["excluded_by_flag"].items())
    return (f"group {name}: {controller} in {trials}: {group['n']} strides compared of {group['n_selected']} "
            f"({group['n_discarded_after_switch']} discarded after a switch, {group['n_flagged']} flagged"
            f"{f': {flags}' if flags else ''})")


def _p_value(p: float | None) -> str:
    if p is None:
        return "-"
    return f"{p:.3g}" if p >= 1e-4 else f"{p:.1e}"


def comparison_table(result: dict[str, Any]) -> str:
    """The groups (definition and counts), then one line per compared field and speed bin
    (all speeds first): means, b − a with its 95 % interval, Welch's p and n of each group."""
    settings = result["settings"]
    lines = [_group_line(name, group) for name, group in result["groups"].items()]
    lines.append(f"discard after switch: {settings['discard_after_switch']} strides; speed bins "
                 f"{settings['speed_bin_m_s']:g} m/s wide; differences are b - a")
    lines.append(
        f"{'w [m/s]':>7} {'field':<34}{'unit':<6}{'mean a':>10} {'mean b':>10} {'b - a':>10} "
        f"{'95 % CI of b - a':>23} {'p':>8} {'n_a':>4} {'n_b':>4}")
    for row in result["differences"]:
        unit = result["fields"][row["field"]]["unit"]
        ci = "-" if row["ci95"] is None else f"[{row['ci95'][0]:.4g}, {row['ci95'][1]:.4g}]"
        speed = "all" if row["speed_bin_m_s"] is None else f"{row['speed_bin_m_s']:g}"
        lines.append(
            f"{speed:>7} {row['field']:<34}{unit:<6}{_fmt(row['mean_a'], 4):>10} {_fmt(row['mean_b'], 4):>10} "
            f"{_fmt(row['mean_diff'], 4):>10} {ci:>23} {_p_value(row['welch_p']):>8} {row['n_a']:>4} {row['n_b']:>4}")
    return "\n".join(lines) + "\n"


#: SI unit of a fidelity figure -> (shown unit, factor): angles in degrees for display only.
_SHOWN_UNITS = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi)}


def _target_text(target: dict[str, float | None], factor: float, digits: int) -> str:
    if target["value"] is not None:
        return f"{target['value'] * factor:.{digits}f} ± {target['tolerance'] * factor:.{digits}g}"
    low, high = target["low"], target["high"]
    if low is not None and high is not None:
        return f"{low * factor:.{digits}f}–{high * factor:.{digits}f}"
    return f"≥ {low * factor:.{digits}f}" if low is not None else f"≤ {high * factor:.{digits}f}"


def fidelity_table(report: dict[str, Any]) -> str:
    """One line per figure of `FidelityReport.to_dict()`: id, reference, the dissertation's value or
    band, RegenLab's value and the residual in the shown unit, ok; then the count within tolerance."""
    rows = [("id", "reference", "dissertation", "RegenLab", "residual", "unit", "ok")]
    for figure in report["figures"]:
        unit, factor = _SHOWN_UNITS.get(figure["unit"], (figure["unit"], 1.0))
        digits = 1 if unit.startswith("deg") else 3
        value, residual = figure["regenlab"], figure["residual"]
        rows.append((figure["id"], figure["reference"], _target_text(figure["dissertation"], factor, digits),
                     _fmt(None if value is None else value * factor, digits),
                     _fmt(None if residual is None else residual * factor, digits), unit,
                     "ok" if figure["ok"] else "FAIL"))
    widths = [max(len(row[column]) for row in rows) for column in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(width) if column in (0, 1, 5) else cell.rjust(width)
                       for column, (cell, width) in enumerate(zip(row, widths))).rstrip() for row in rows]
    within = sum(1 for figure in report["figures"] if figure["ok"])
    lines.append(f"{within} of {len(report['figures'])} figures within tolerance")
    lines.extend(f"outside: {figure_id}" for figure_id in report["failed"])
    return "\n".join(lines) + "\n"


def prediction_table(result: dict[str, Any]) -> str:
    """One line per predicted swing: configuration, peak flexion, terminal velocity and the swing
    phases' electrical energy [J]; then the summary's recorded-against-predicted means and warnings."""
    lines = [f"{'#':>4} {'configuration':<24}{'peak [deg]':>10} {'v_end [deg/s]':>13} {'E_E flex [J]':>12} "
             f"{'E_E ext [J]':>11} {'E_E swing [J]':>13}  saturated"]
    for stride in result["strides"]:
        phases = stride["phases"]
        lines.append(f"{stride['index']:>4} {stride['configuration']:<24}{math.degrees(stride['peak_flexion_rad']):>10.1f} "
                     f"{math.degrees(stride['terminal_velocity_rad_s']):>13.0f} "
                     f"{phases['swing_flexion']['electrical_j']:>12.3f} {phases['swing_extension']['electrical_j']:>11.3f} "
                     f"{stride['electrical_j']:>13.3f}  {stride['saturated_samples']}")
    summary = result["summary"]
    lines.append(f"{summary['n_strides']} strides; swing electrical energy predicted {_fmt(summary['mean_electrical_j'])} J, "
                 f"recorded {_fmt(summary['recorded_mean_electrical_j'])} J (means)")
    lines.extend(f"warning: {warning}" for warning in result["warnings"])
    return "\n".join(lines) + "\n"


def identification_table(result: Any) -> str:
    """The identified parameters with their 95 % intervals, the fit quality and what was left out."""
    record = result.to_dict()
    lines = [f"friction frame: {record['friction_frame']}", f"{'parameter':<40} {'value':>12}  95 % interval"]
    for name, (lo, hi) in record["ci95"].items():
        value = result.fit.values[name]
        lines.append(f"{name:<40} {value:>12.5g}  [{lo:.5g}, {hi:.5g}]")
    lines.append(f"R² {_fmt(record['r2'], 4)}, residual RMS {record['rms_residual_nm']:.4g} N·m, "
                 f"strides used {record['strides_used']}, samples used {record['samples_used']}")
    rejected = ", ".join(f"{count} {reason.replace('_', ' ')}" for reason, count in record["samples_rejected"].items())
    lines.append(f"samples left out: {rejected}")
    for stride in record["strides_rejected"]:
        lines.append(f"stride {stride['index']} at {stride['t_start_s']:.2f} s left out: {stride['reason']}")
    return "\n".join(lines) + "\n"
