"""`regenlab optimal servo`: the Appendix I problem from the command line."""

from __future__ import annotations

import argparse
import math
import sys

import orjson
from pydantic import ValidationError

from regenlab_schema.optimal import ServoProblem

from ..errors import RegenLabError

#: command-line option → ServoProblem field
OPTIONS = {
    "--inertia": "inertia_kg_m2", "--friction": "friction_nms_rad", "--torque-constant": "torque_constant_nm_per_a",
    "--resistance": "resistance_ohm", "--horizon": "horizon_s", "--velocity0": "velocity0_rad_s",
    "--position0": "position0_rad", "--torque": "torque_nm", "--position-goal": "position_goal_rad",
    "--position-weight": "position_weight_j_per_rad2", "--velocity-goal": "velocity_goal_rad_s",
    "--velocity-weight": "velocity_weight_j_s2_per_rad2", "--points": "points",
}
_REQUIRED = ("--inertia", "--friction", "--torque-constant", "--resistance", "--horizon", "--velocity0")


class ServoInputError(RegenLabError):
    """An option of `regenlab optimal servo` is out of its range; the message names it."""


def servo_problem(args: argparse.Namespace) -> ServoProblem:
    """The ServoProblem of the given options; a bad value names its option and range."""
    given = {field: getattr(args, field) for field in OPTIONS.values() if getattr(args, field) is not None}
    try:
        return ServoProblem(**given)
    except ValidationError as exc:
        first = exc.errors()[0]
        option = next(name for name, field in OPTIONS.items() if field == first["loc"][0])
        raise ServoInputError(f"{option}: {first['msg']}") from None


def cmd_servo(args: argparse.Namespace) -> int:
    """The optimal damping B*(t) of (5.19) and the energy it regenerates, (5.15)–(5.22)."""
    from .servo import solve_servo

    problem = servo_problem(args)
    solution = solve_servo(problem)
    if args.json:
        sys.stdout.buffer.write(orjson.dumps(solution, option=orjson.OPT_INDENT_2) + b"\n")
        return 0
    damping = solution["damping_nms_rad"]
    print(f"B_MPT = {solution['b_mpt']:.6g}, B_EFF = {solution['b_eff']:.6g}, B_E = {solution['b_e']:.6g} N·m·s/rad; "
          f"λ = ±{solution['eigenvalues'][1]:.6g} 1/s")
    print(f"B*(0) = {damping[0]:.6g} → B*(T) = {damping[-1]:.6g} N·m·s/rad over T = {problem.horizon_s:g} s; "
          f"E = {solution['energy_j']:.6g} J (negative: regenerated), J = {solution['cost_j']:.6g} J")
    return 0


def cmd_swing(args: argparse.Namespace) -> int:
    """The optimal current of one swing phase on the reference gait, by shooting (Appendix II)."""
    from ..model_files import load_model_file
    from .swing import reference_phase, solve_swing_phase

    from regenlab_schema import DeviceProfile

    device = DeviceProfile() if args.device is None else load_model_file(
        DeviceProfile, args.device, "device profile", read=DeviceProfile.read_stored_json)
    solution = solve_swing_phase(reference_phase(args.speed, args.phase), device)
    payload = solution.to_dict()
    if args.json:
        sys.stdout.buffer.write(orjson.dumps(payload, option=orjson.OPT_INDENT_2) + b"\n")
        return 0
    print(f"{args.phase} at {args.speed:g} m/s over {payload['horizon_s']:.3f} s: E = {payload['energy_j']:.4f} J "
          f"(negative: regenerated), J = {payload['cost_j']:.4f} J; θ_K(T) = "
          f"{math.degrees(payload['terminal_knee_angle_rad']):.2f}° (goal {math.degrees(payload['knee_angle_goal_rad']):.2f}°), "
          f"θ̇_K(T) = {math.degrees(payload['terminal_knee_velocity_rad_s']):.1f} °/s; boundary error "
          f"{payload['boundary_error']:.2g} after {payload['iterations']} integrations")
    return 0


def _speeds(text: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated walking speeds, got {text!r}") from None


def cmd_suggest(args: argparse.Namespace) -> int:
    """Control-law parameters fitted to the optimal swing at each speed within their clinical
    ranges, and what they would change: the record a `suggest` job keeps."""
    from ..model_files import load_model_file
    from .suggest import FITTED_FIELDS
    from .suggestion import reference_cases, suggestion_record

    from regenlab_schema import ControllerParams, DeviceProfile

    device = DeviceProfile() if args.device is None else load_model_file(
        DeviceProfile, args.device, "device profile", read=DeviceProfile.read_stored_json)
    current = ControllerParams() if args.parameters is None else load_model_file(
        ControllerParams, args.parameters, "parameters file")
    record = suggestion_record(reference_cases(args.speeds), device, current)
    if args.json:
        sys.stdout.buffer.write(orjson.dumps(record, option=orjson.OPT_INDENT_2) + b"\n")
        return 0
    suggested = record["parameters"]["suggested"]
    print("suggested: " + ", ".join(f"{name} = {suggested[name]:.4g}" for name in FITTED_FIELDS))
    for item in record["constrained"]:
        low, high = item["clinical_range"]
        print(f"  {item['name']}: the fit gave {item['fitted']:.4g}, outside its clinical range [{low:g}, {high:g}]")
    for failed in record["cases_failed"]:
        print(f"  left out: {failed['case']} {failed['phase'] or ''}: {failed['error']}")
    print(f"{'w [m/s]':>8} {'swing regeneration [J]: baseline':>33} {'current':>8} {'suggested':>10} "
          f"{'peak [°]':>9} {'impact [°/s]':>13}")
    for row in record["figures"]:
        b, c, g = row["baseline"], row["current"], row["suggested"]
        print(f"{row['walking_speed_m_s']:>8.2f} {-b['swing_electrical_j']:>33.3f} {-c['swing_electrical_j']:>8.3f} "
              f"{-g['swing_electrical_j']:>10.3f} {math.degrees(g['peak_flexion_rad']):>9.1f} "
              f"{math.degrees(g['terminal_knee_velocity_rad_s']):>13.1f}")
    return 0


def register_optimal_commands(commands: argparse._SubParsersAction) -> None:
    """The `optimal` group: `servo` (Appendix I) and `swing` (Appendix II); and `suggest`."""
    optimal = commands.add_parser("optimal", help="optimal regeneration (dissertation Appendices I-II)")
    group = optimal.add_subparsers(dest="optimal_command", required=True, metavar="PROBLEM")
    servo = group.add_parser("servo", help="optimal damping B*(t) of the generic servo problem (Appendix I)",
                             description="The mass-damper on a DC motor of Fig 5.14, (5.10)-(5.11), its regeneration "
                                         "over a fixed horizon maximised by Pontryagin's principle (5.15)-(5.22).")
    helps = {field: info.description for field, info in ServoProblem.model_fields.items()}
    for option, field in OPTIONS.items():
        kind = int if field == "points" else float
        servo.add_argument(option, dest=field, type=kind, required=option in _REQUIRED, metavar="N" if kind is int
                           else "X", help=helps[field])
    servo.add_argument("--json", action="store_true",
                       help="print {t_s, damping_nms_rad, b_mpt, b_eff, energy_j, eigenvalues, ...}")
    servo.set_defaults(run=cmd_servo)
    swing = group.add_parser("swing", help="optimal current of a swing phase on the reference gait (Appendix II)",
                             description="Swing flexion or extension on the reference gait, (5.23)-(5.30) solved by "
                                         "shooting with Table 5.4's weights and section 5.3.3's goals.")
    swing.add_argument("--speed", type=float, default=1.0, help="walking speed of the reference gait [m/s]")
    swing.add_argument("--phase", choices=["swing_flexion", "swing_extension"], default="swing_flexion")
    swing.add_argument("--device", help="device profile JSON (default: the default, calibrated profile)")
    swing.add_argument("--json", action="store_true",
                       help="print {t_s, knee_angle_rad, current_a, knee_damping_nms_rad, energy_j, cost_j, ...}")
    swing.set_defaults(run=cmd_swing)
    suggest = commands.add_parser("suggest", help="control-law parameters fitted to the optimal swing (Appendix II)",
                                  description="Laws (5.7)/(5.8) and (5.9) fitted to the optimal swing of the reference "
                                              "gait at each speed within their clinical ranges, simulated beside the "
                                              "baseline and the current ones (what a suggestion job records).")
    suggest.add_argument("--speeds", type=_speeds, default=[0.8, 1.0, 1.2], help="walking speeds [m/s]")
    suggest.add_argument("--device", help="device profile JSON (default: the default, calibrated profile)")
    suggest.add_argument("--parameters", metavar="FILE",
                         help="the current control-law parameters (ControllerParams fields; default Table 5.3)")
    suggest.add_argument("--json", action="store_true",
                         help="print the record: {parameters: {current, fitted, suggested}, constrained, figures, ...}")
    suggest.set_defaults(run=cmd_suggest)
