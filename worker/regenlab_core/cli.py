"""`regenlab` command line: analyse and compare logs, simulate strides, generate synthetic trials,
report the fidelity to the dissertation's figures.

Runs with no server.  Input problems go to stderr with exit status 2; other failures exit 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import orjson

from regenlab_schema import ControllerParams, DeviceProfile, PwmDriveParams
from regenlab_schema.pwm_drive import KNEE_DRIVE_NAMES, knee_drive_preset

from .errors import RegenLabError

EXIT_INPUT_ERROR = 2

Command = Callable[[argparse.Namespace], int]
DRIVE_METAVAR = "|".join((*KNEE_DRIVE_NAMES, "FILE"))


def _load_device(path: str | None) -> DeviceProfile | None:
    from .model_files import load_model_file

    return None if path is None else load_model_file(DeviceProfile, path, "device profile", read=DeviceProfile.read_stored_json)


def _load_parameters(path: str | None) -> ControllerParams:
    """Control-law parameters from a JSON object of `ControllerParams` fields; the fields it
    leaves out take their defaults (Table 5.3), an unknown name is an error naming it."""
    from .model_files import load_model_file

    return ControllerParams() if path is None else load_model_file(ControllerParams, path, "parameters file")


def _load_drive(spec: str) -> PwmDriveParams | None:
    """`--drive`: a knee drive name (`KNEE_DRIVE_NAMES`: the ideal damper or a PWM preset) or a
    `PwmDriveParams` JSON file; None for the ideal damper."""
    from .pwm.cli import load_motor

    return knee_drive_preset(spec) if spec in KNEE_DRIVE_NAMES else load_motor(spec)


def _print_json(value: object) -> None:
    sys.stdout.buffer.write(orjson.dumps(value, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY))
    sys.stdout.buffer.write(b"\n")


def _float_list(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc
    if not values:
        raise argparse.ArgumentTypeError("expected at least one number")
    return values


def cmd_analyze(args: argparse.Namespace) -> int:
    """`regenlab analyze LOG`: per-stride table, or the full analysis as JSON."""
    from .analysis import analyze
    from .logio import read_trial
    from .report import stride_table

    samples = read_trial(args.log, device=_load_device(args.device), name=str(args.log))
    result = analyze(samples)
    if args.json:
        _print_json(result.to_dict())
    else:
        sys.stdout.write(stride_table(result))
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """`regenlab simulate`: swing phases of the reference gait under each configuration, with the
    ideal damper or a passive PWM drive (`--drive`)."""
    from .report import friction_line, simulation_table, simulation_to_dict
    from .simulate import simulate_swing_reference

    device = _load_device(args.device) or DeviceProfile()
    params = _load_parameters(args.parameters)
    drive_model = _load_drive(args.drive)
    rows = []
    for speed in args.speeds:
        for configuration in args.configurations:
            result = simulate_swing_reference(speed, configuration, device, params, drive_model=drive_model)
            rows.append(simulation_to_dict(speed, configuration, result))
    if args.json:
        _print_json({"device": device.model_dump(mode="json"), "simulations": rows})
    else:
        sys.stdout.write(friction_line(device) + simulation_table(rows))
    return 0


def cmd_generate_trial(args: argparse.Namespace) -> int:
    """`regenlab generate-trial`: a synthetic trial log plus its ground truth beside it."""
    from .logio import McapLayout, write_csv, write_mcap
    from .synthetic import TrialSpec, generate_trial

    spec = TrialSpec(
        speeds_m_s=tuple(args.speeds),
        strides_per_speed=args.strides,
        switch_every=args.switch_every,
        sample_rate_hz=args.rate,
        seed=args.seed,
    )
    trial = generate_trial(spec, device=_load_device(args.device) or DeviceProfile(),
                           params=_load_parameters(args.parameters))
    out = Path(args.out)
    if out.suffix.lower() == ".csv":
        write_csv(out, trial.samples)
    else:
        layout = McapLayout(
            chunked=not args.unchunked,
            compression=args.compression,
            encoding=args.encoding,
        )
        write_mcap(out, trial.samples, layout)
    truth = out.with_name(out.stem + ".truth.json")  # trial.mcap -> trial.truth.json
    truth.write_bytes(orjson.dumps(trial.truth_dict(), option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY))
    print(f"wrote {out} ({len(trial.samples)} samples, {len(trial.truth)} full strides) and {truth}")
    return 0


def cmd_predict(args: argparse.Namespace) -> int:
    """`regenlab predict LOG --parameters FILE`: every swing of the log re-simulated under those
    parameters, driven by the stride's own recorded inputs."""
    from .logio import read_trial
    from .predict import predict_trial
    from .report import prediction_table

    samples = read_trial(args.log, device=_load_device(args.device), name=str(args.log))
    drive_model = _load_drive(args.drive)
    result = predict_trial(samples, _load_parameters(args.parameters), configuration=args.configuration,
                           drive_model=drive_model)
    if args.json:
        _print_json(result)
    else:
        sys.stdout.write(prediction_table(result))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """`regenlab compare LOG [LOG...] --a LABEL --b LABEL`: the strides of controller `--b` in
    the logs against those of `--a` (statistics, differences, average strides)."""
    from .analysis import analyze
    from .average_stride import StrideSignals
    from .comparison import compare
    from .errors import ParameterError
    from .logio import read_trial
    from .report import comparison_table
    from .stride_groups import GroupSpec, TrialStrides

    paths = [str(path) for path in args.logs]
    twice = sorted({path for path in paths if paths.count(path) > 1})
    if twice:
        raise ParameterError("logs", f"listed twice: {', '.join(twice)}")
    device = _load_device(args.device)
    trials = []
    for path in args.logs:
        samples = read_trial(path, device=device, name=str(path))
        records = [stride.to_dict() for stride in analyze(samples).strides]
        numeric = {name: values for name, values in samples.signals.items() if values.dtype != object}
        signals = StrideSignals({"t_s": samples.t_s, **numeric}, samples.device.drive)
        trials.append(TrialStrides(trial_id=str(path), name=path.name, strides=records, signals=signals))
    result = compare(GroupSpec(tuple(trials), args.a), GroupSpec(tuple(trials), args.b),
                     discard_after_switch=args.discard_after_switch, speed_bin_m_s=args.speed_bin,
                     time_base=args.time_base)
    if args.json:
        _print_json(result)
    else:
        sys.stdout.write(comparison_table(result))
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    """`regenlab identify LOG`: the drive friction of (5.1) (and with --leg I and m·l of (5.4)) from the
    log's swing phases, as a new device profile with 95 % intervals."""
    from .identify import IdentifyOptions, identify
    from .logio import read_trial
    from .report import identification_table

    samples = read_trial(args.log, device=_load_device(args.device), name=str(args.log))
    result = identify(samples, options=IdentifyOptions(identify_leg=args.leg))
    if args.json:
        _print_json(result.to_dict())
    else:
        sys.stdout.write(identification_table(result))
    return 0


EXIT_OUTSIDE_TOLERANCE = 1


def cmd_fidelity(args: argparse.Namespace) -> int:
    """`regenlab fidelity`: every dissertation figure RegenLab recomputes against the dissertation's
    value or band; exit status 1 when one is outside its tolerance."""
    from .fidelity import fidelity_report
    from .report import fidelity_table

    report = fidelity_report(_load_device(args.device), _load_parameters(args.parameters)).to_dict()
    if args.json:
        _print_json(report)
    else:
        sys.stdout.write(fidelity_table(report))
    return 0 if report["passed"] else EXIT_OUTSIDE_TOLERANCE


PARAMETERS_HELP = ("control-law parameters: a JSON object of ControllerParams fields (schema/regenlab_schema/"
                   "control.py); fields left out take their defaults (Table 5.3), an unknown name is an error")

Registrar = Callable[[argparse._SubParsersAction], None]


def build_parser(registrars: Sequence[Registrar] = ()) -> argparse.ArgumentParser:
    """The argument parser: the core's subcommands, plus those each registrar adds."""
    parser = argparse.ArgumentParser(prog="regenlab", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    register_core_commands(commands)
    for register in registrars:
        register(commands)
    return parser


def register_core_commands(commands: argparse._SubParsersAction) -> None:
    """analyze, compare, identify, predict, simulate, generate-trial and fidelity: everything that runs with no server.

    Also the `drive` group (passive PWM braking: damping, invert, table) from pwm.cli and the
    `optimal` group (optimal regeneration: servo) from optimal.cli, and the `actuator` group
    (crank-slider paper: evaluate, optimize) from crank_slider.cli.
    """
    from .crank_slider.cli import register_actuator_commands
    from .optimal.cli import register_optimal_commands
    from .pwm.cli import register_drive_commands

    analyze = commands.add_parser("analyze", help="per-stride energy of a trial log (MCAP or CSV)")
    analyze.add_argument("log", type=Path, help="trial log: MCAP, or CSV with t_s and the contract's columns")
    analyze.add_argument("--device", help="device profile JSON (overrides the log's regenlab.device record)")
    analyze.add_argument("--json", action="store_true", help="print {strides, summary, warnings} as JSON")
    analyze.set_defaults(run=cmd_analyze)

    compare = commands.add_parser("compare", help="compare two controllers' strides across trial logs")
    compare.add_argument("logs", type=Path, nargs="+", metavar="LOG", help="trial logs (MCAP or CSV)")
    compare.add_argument("--a", required=True, metavar="LABEL", help="controller label of group a, the reference")
    compare.add_argument("--b", required=True, metavar="LABEL", help="controller label of group b")
    compare.add_argument("--discard-after-switch", type=int, default=3, metavar="N",
                         help="strides ignored after each controller switch (default 3, dissertation section 5.4.1)")
    compare.add_argument("--speed-bin", type=float, default=0.1, metavar="W", help="walking-speed bin width [m/s]")
    compare.add_argument("--time-base", choices=["stride", "toe_off"], default="stride",
                         help="average strides over percent of stride, or aligned at toe-off")
    compare.add_argument("--device", help="device profile JSON (overrides the logs' regenlab.device records)")
    compare.add_argument("--json", action="store_true", help="print {groups, differences, average_strides, ...}")
    compare.set_defaults(run=cmd_compare)

    predict = commands.add_parser("predict", help="re-simulate a trial's swings under other control-law parameters")
    predict.add_argument("log", type=Path, help="trial log: MCAP, or CSV with t_s and the contract's columns")
    predict.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    predict.add_argument("--configuration", metavar="baseline|optimized_swing|optimized_stance_swing",
                         help="simulate every stride under this configuration (default: each stride's recorded one)")
    predict.add_argument("--drive", default="ideal", metavar=DRIVE_METAVAR,
                         help="motor drive: the ideal damper (default), a passive PWM preset, or a regenlab.pwm_drive JSON file")
    predict.add_argument("--device", help="device profile JSON (overrides the log's regenlab.device record)")
    predict.add_argument("--json", action="store_true", help="print {strides, summary, warnings} as JSON")
    predict.set_defaults(run=cmd_predict)

    identify = commands.add_parser("identify", help="identify the drive friction (and the leg) from a log's swings")
    identify.add_argument("log", type=Path, help="trial log: MCAP, or CSV with t_s and the contract's columns")
    identify.add_argument("--device", help="device profile JSON (overrides the log's regenlab.device record): the "
                          "frame of the friction and the known parameters")
    identify.add_argument("--leg", action="store_true", help="also identify the leg's I and m·l of (5.4)")
    identify.add_argument("--json", action="store_true",
                          help="print {drive, leg?, ci95, r2, rms_residual_nm, strides_used, ...}")
    identify.set_defaults(run=cmd_identify)

    simulate = commands.add_parser("simulate", help="simulate swing phases on the reference gait")
    simulate.add_argument("--speeds", type=_float_list, default=[0.8, 1.0, 1.2], help="walking speeds [m/s]")
    simulate.add_argument(
        "--configurations",
        type=lambda text: [part.strip() for part in text.split(",") if part.strip()],
        default=["baseline", "optimized_swing"],
        help="controller configurations, comma-separated",
    )
    simulate.add_argument("--device", help='device profile JSON (default: Table 5.2 friction on the lead screw; '
                          '{"drive": {"friction_frame": "knee"}} reads it literally at the knee)')
    simulate.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    simulate.add_argument(
        "--drive",
        default="ideal",
        metavar=DRIVE_METAVAR,
        help="motor drive: the ideal damper (default), a passive PWM preset, or a regenlab.pwm_drive JSON file",
    )
    simulate.add_argument("--json", action="store_true", help="print JSON")
    simulate.set_defaults(run=cmd_simulate)

    generate = commands.add_parser("generate-trial", help="write a synthetic trial log and its ground truth")
    generate.add_argument("--out", required=True, help="output file: .mcap or .csv; truth goes to *.truth.json")
    generate.add_argument("--speeds", type=_float_list, default=[0.8, 1.0, 1.2], help="walking speeds [m/s]")
    generate.add_argument("--strides", type=int, default=45, help="full strides per speed")
    generate.add_argument("--switch-every", type=int, default=15, help="strides between controller switches")
    generate.add_argument("--rate", type=float, default=500.0, help="sample rate [Hz]")
    generate.add_argument("--seed", type=int, default=0, help="random seed for noise and variability")
    generate.add_argument("--compression", choices=["none", "lz4", "zstd"], default="zstd")
    generate.add_argument("--encoding", choices=["per_sample", "block", "both"], default="per_sample")
    generate.add_argument("--unchunked", action="store_true", help="write an unchunked MCAP")
    generate.add_argument("--device", help="device profile JSON")
    generate.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    generate.set_defaults(run=cmd_generate_trial)

    fidelity = commands.add_parser(
        "fidelity", help="the sources' figures against what RegenLab computes",
        description="Every figure of the dissertation and the crank-slider paper RegenLab recomputes (Fig 3.5, "
                    "Table 4.1, Figs 4.4-4.5, the chapter 5 swing model and a demo trial, Appendices I-II, the "
                    "crank-slider paper's Tables IV-V) with the source's value or band, "
                    "RegenLab's value, the residual and the inputs used. Exit status 0 when every figure is "
                    "within its tolerance, 1 when any is outside it, 2 for an input problem.")
    fidelity.add_argument("--device", help="device profile JSON (default: the default profile)")
    fidelity.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    fidelity.add_argument("--json", action="store_true", help="print {figures, passed, failed, profile, params}")
    fidelity.set_defaults(run=cmd_fidelity)
    register_drive_commands(commands)
    register_optimal_commands(commands)
    register_actuator_commands(commands)


def main(argv: Sequence[str] | None = None, registrars: Sequence[Registrar] = ()) -> int:
    """Entry point; returns the process exit status."""
    args = build_parser(registrars).parse_args(argv)
    try:
        return int(args.run(args))
    except (RegenLabError, OSError) as exc:
        print(f"regenlab {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT_ERROR


if __name__ == "__main__":
    sys.exit(main())
