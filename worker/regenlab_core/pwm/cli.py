"""`regenlab drive ...`: the passive PWM drive model from the command line (chapters 3–4).

    regenlab drive damping --u U --omega W [--motor table3.2|table4.1|FILE] [--json]
    regenlab drive invert --damping D --omega W [--motor ...] [--json]
    regenlab drive table --out FILE [--format json|c] [--motor ...] [resolution options] [--json]

All values are magnitudes at the motor shaft (damping resists motion).  FILE is a JSON
`PwmDriveParams`.  Bad values and files are input errors (exit status 2).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import orjson

from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams

from ..errors import RegenLabError
from ..model_files import load_model_file

if TYPE_CHECKING:
    from .lookup import ErrorReport

#: Newton iteration limit for one-shot `invert` calls from u0 = 0.5: from a cold start the
#: safeguarded iteration needs at most about 8 steps on both presets, so 50 always converges
#: where the target is achievable while still bounding the work.
CLI_MAX_ITERATIONS = 50


class DriveInputError(RegenLabError):
    """A `regenlab drive` argument or motor file is unusable."""


def load_motor(spec: str) -> PwmDriveParams:
    """A preset name (`table3.2`, `table4.1`, Tables 3.2 and 4.1) or a PwmDriveParams JSON file."""
    if spec in PWM_DRIVE_PRESETS:
        return PWM_DRIVE_PRESETS[spec]
    return load_model_file(PwmDriveParams, spec, "motor parameter file")


def _finite(name: str, value: float, *, minimum: float | None = None, maximum: float | None = None) -> float:
    if not math.isfinite(value) or (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        bounds = f"[{minimum if minimum is not None else '-inf'}, {maximum if maximum is not None else 'inf'}]"
        raise DriveInputError(f"{name}: {value} is outside {bounds}")
    return value


def _emit(args: argparse.Namespace, payload: dict[str, object], line: str) -> None:
    if args.json:
        sys.stdout.buffer.write(orjson.dumps(payload, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY) + b"\n")
    else:
        print(line)


def cmd_damping(args: argparse.Namespace) -> int:
    """`regenlab drive damping`: |z(u, ω)| (3.15), regime, i_AVG and regenerated power (3.24)."""
    from .averaged import REGIME_NAMES, Regime, operating_points

    duty = _finite("--u", args.u, minimum=0.0, maximum=1.0)
    speed = _finite("--omega", args.omega)
    params = load_motor(args.motor)
    point = operating_points(duty, speed, params)
    regime = REGIME_NAMES[Regime(int(point.regime))]
    payload = {
        "damping_nms_rad": float(point.damping_nms_rad),
        "regime": regime,
        "avg_current_a": float(point.avg_current_a),
        "regenerated_power_w": float(point.regenerated_power_w),
    }
    _emit(args, payload, f"{params.name}: u = {duty:g}, ω = {speed:g} rad/s → |z| = {payload['damping_nms_rad']:.6g} "
          f"N·m·s/rad ({regime}), i_AVG = {payload['avg_current_a']:.6g} A, "
          f"regenerated {payload['regenerated_power_w']:.6g} W")
    return 0


def cmd_invert(args: argparse.Namespace) -> int:
    """`regenlab drive invert`: the duty cycle giving a damping, Newton (3.17)–(3.19) from u0 = 0.5."""
    from .inversion import invert_damping

    target = _finite("--damping", args.damping, minimum=0.0)
    speed = _finite("--omega", args.omega)
    params = load_motor(args.motor)
    result = invert_damping(target, speed, params, u_start=0.5, max_iterations=CLI_MAX_ITERATIONS)
    payload = {"u": float(result.u), "achievable": bool(result.achievable), "iterations": int(result.iterations)}
    verdict = "achievable" if payload["achievable"] else "not achievable, saturated"
    _emit(args, payload, f"{params.name}: |z| = {target:g} N·m·s/rad at ω = {speed:g} rad/s → u = {payload['u']:.6g} "
          f"({verdict}, {payload['iterations']} Newton iterations)")
    return 0


def _report_lines(report: ErrorReport) -> str:
    lines = [f"error vs the averaged model on a test grid {report.density}x finer than the cells:"]
    for label, region in (("table", report.table), ("plane", report.plane)):
        lines.append(
            f"  {label}: {region.points} points, current max {region.max_abs_current_error_a:.4g} A "
            f"rms {region.rms_current_error_a:.4g} A, damping max {region.max_abs_damping_error_nms_rad:.4g} "
            f"rms {region.rms_damping_error_nms_rad:.4g} N·m·s/rad "
            f"(max {100 * region.max_damping_error_fraction_of_max:.3g} % of z(1, ω))")
    return "\n".join(lines)


def cmd_table(args: argparse.Namespace) -> int:
    """`regenlab drive table`: write the section 4.4.2 feedforward (plane (4.15) + lookup table)."""
    from .lookup import TableAxes, build_table, table_to_dict, to_c_header

    out = Path(args.out)
    kind = args.format or ("c" if out.suffix.lower() in (".h", ".c") else "json")
    for name, count in (("--n-current", args.n_current), ("--n-velocity", args.n_velocity)):
        _finite(name, count, minimum=2, maximum=4096)
    axes = TableAxes(current_max_a=_finite("--current-max", args.current_max, minimum=1e-6, maximum=1e4),
                     n_current=args.n_current, n_velocity=args.n_velocity,
                     velocity_max_rad_s=_finite("--velocity-max", args.velocity_max, minimum=1e-3, maximum=1e6))
    if args.plane_current_max is not None:
        _finite("--plane-current-max", args.plane_current_max, minimum=1e-6)
    params = load_motor(args.motor)
    table = build_table(params, axes, plane_current_max_a=args.plane_current_max)
    if kind == "c":
        out.write_text(to_c_header(table), encoding="utf-8")
    else:
        out.write_bytes(orjson.dumps(table_to_dict(table)))
    report = table.report
    summary = {"out": str(out), "format": kind, "shape": [axes.n_current, axes.n_velocity],
               "current_step_a": axes.current_step_a, "velocity_step_rad_s": axes.velocity_step_rad_s,
               "plane": asdict(table.plane), "report": asdict(report)}
    _emit(args, summary, f"wrote {out} ({kind}, {axes.n_current} × {axes.n_velocity}, steps "
          f"{1000 * axes.current_step_a:.4g} mA × {axes.velocity_step_rad_s:.4g} rad/s)\n{_report_lines(report)}")
    return 0


def _positive_int(text: str) -> int:
    try:
        return int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from exc


def register_drive_commands(commands: argparse._SubParsersAction) -> None:
    """The `drive` command group: damping, invert and table (passive PWM, chapters 3–4)."""
    drive = commands.add_parser("drive", help="passive PWM braking model: damping, inversion, lookup table")
    group = drive.add_subparsers(dest="drive_command", required=True, metavar="DRIVE_COMMAND")
    motor_help = "motor parameters: table3.2 (default), table4.1, or a PwmDriveParams JSON file"

    damping = group.add_parser("damping", help="damping |z(u, ω)|, regime, current and power at one point")
    damping.add_argument("--u", type=float, required=True, help="duty cycle in [0, 1]")
    damping.add_argument("--omega", type=float, required=True, help="motor speed [rad/s]")
    damping.set_defaults(run=cmd_damping)

    invert = group.add_parser("invert", help="duty cycle for a desired damping (Newton (3.17)–(3.19))")
    invert.add_argument("--damping", type=float, required=True, help="desired damping magnitude [N·m·s/rad]")
    invert.add_argument("--omega", type=float, required=True, help="motor speed [rad/s]")
    invert.set_defaults(run=cmd_invert)

    table = group.add_parser("table", help="write the plane + lookup-table feedforward (4.15) and its error")
    table.add_argument("--out", required=True, help="output file (.h for a C header, otherwise JSON)")
    table.add_argument("--format", choices=["json", "c"], help="output format (default from the file suffix)")
    table.add_argument("--current-max", type=float, default=2.0, help="top of the current axis [A] (default 2)")
    table.add_argument("--n-current", type=_positive_int, default=400, help="current rows (default 400)")
    table.add_argument("--velocity-max", type=float, default=1200.0, help="top of the speed axis [rad/s] (default 1200)")
    table.add_argument("--n-velocity", type=_positive_int, default=130, help="speed columns (default 130)")
    table.add_argument("--plane-current-max", type=float, default=None,
                       help="fit the plane to currents up to this [A] (default twice --current-max)")
    table.set_defaults(run=cmd_table)

    for sub in (damping, invert, table):
        sub.add_argument("--motor", default="table3.2", help=motor_help)
        sub.add_argument("--json", action="store_true", help="print JSON")
