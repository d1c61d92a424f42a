"""`regenlab actuator ...`: the crank-slider actuator of the crank-slider paper from the command line.

    regenlab actuator evaluate --model basic|coulomb|efficiency --capacitance-f C --spring-nm-rad K
        --a-m A --d-m D --gamma-rad G --phi-l-rad P --lead-mm L --charge0-c Q [--c-m 0]
        [--body-mass-kg M] [--cadence slow|natural|fast] [--json]
    regenlab actuator optimize --model M [--population 200] [--generations 100] [--seed S]
        [--selection generational|greedy] [--mutation per_habitat|per_variable] [--mutation-probability 0.02] [--json]

`evaluate` prints feasibility (with the reason when infeasible, exit status 0), Δq_C, Δ capacitor
energy, human energy, (W19) tracking, peak (W20) force and max |u|; `optimize` runs BBO (Table I)
over Table II (Table I's reading by default, mealpy's scheme with greedy / per_variable) and prints
the best design, its evaluation and the cost history.  Values outside their ranges are input errors
(exit status 2) naming the option.
"""

from __future__ import annotations

import argparse
import sys

import orjson
from pydantic import ValidationError

from regenlab_schema import (
    ACTUATOR_MODELS,
    BBO_MUTATIONS,
    BBO_SELECTIONS,
    BallscrewFriction,
    BboSettings,
    CrankSliderDesign,
)

from ..errors import RegenLabError
from .gait_input import CADENCE_SOURCE_NAMES, DEFAULT_BODY_MASS_KG, winter_knee_gait

#: `evaluate`'s options, by the `CrankSliderDesign` field each sets
DESIGN_OPTIONS: dict[str, str] = {
    "capacitance_f": "--capacitance-f", "spring_nm_rad": "--spring-nm-rad", "a_m": "--a-m", "d_m": "--d-m",
    "gamma_rad": "--gamma-rad", "phi_l_rad": "--phi-l-rad", "lead_mm_per_rev": "--lead-mm",
    "charge0_c": "--charge0-c",
}
SUMMARY_FIELDS = ("feasible", "delta_charge_c", "delta_energy_j", "human_energy_j", "rms_tracking_rad",
                  "peak_axial_force_n", "u_max")


class ActuatorInputError(RegenLabError):
    """A `regenlab actuator` argument is unusable."""


def _validated(model: type, values: dict[str, object], options: dict[str, str]):
    try:
        return model(**values)
    except ValidationError as error:
        first = error.errors()[0]
        name = str(first["loc"][0]) if first["loc"] else ""
        raise ActuatorInputError(f"{options.get(name, name)}: {first['msg']}") from None


def _gait(args: argparse.Namespace, step_s: float | None = None):
    from .gait_input import DEFAULT_STEP_S

    try:
        return winter_knee_gait(args.cadence, args.body_mass_kg, step_s or DEFAULT_STEP_S)
    except RegenLabError as error:
        raise ActuatorInputError(str(error).replace("body_mass_kg", "--body-mass-kg")) from None


def _fixed(args: argparse.Namespace):
    from regenlab_schema import CrankSliderFixed

    return _validated(CrankSliderFixed, {"offset_c_m": args.c_m}, {"offset_c_m": "--c-m"})


def _ballscrew(args: argparse.Namespace) -> BallscrewFriction:
    values = {"pitch_radius_m": args.pitch_radius_m, "preload_n": args.preload_n}
    return _validated(BallscrewFriction, {k: v for k, v in values.items() if v is not None},
                      {"pitch_radius_m": "--pitch-radius-m", "preload_n": "--preload-n"})


def _emit(args: argparse.Namespace, payload: dict[str, object], line: str) -> None:
    if args.json:
        sys.stdout.buffer.write(orjson.dumps(payload, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY) + b"\n")
    else:
        print(line)


def _summary_line(result: dict[str, object]) -> str:
    if not result["feasible"]:
        return f"infeasible: {result['reason']}"
    return (f"Δq_C = {result['delta_charge_c']:.4f} C, ΔE_C = {result['delta_energy_j']:.3f} J, human "
            f"{result['human_energy_j']:.3f} J, RMS (W19) {result['rms_tracking_rad']:.3g} rad, peak axial force "
            f"{result['peak_axial_force_n']:.0f} N, max |u| {result['u_max']:.3f}")


def cmd_evaluate(args: argparse.Namespace) -> int:
    """`regenlab actuator evaluate`: one design on one stride (u-inversion (W13)–(W17), simulation, (W19), (W20))."""
    from .design import evaluate_design

    design = _validated(CrankSliderDesign, {field: getattr(args, field) for field in DESIGN_OPTIONS}, DESIGN_OPTIONS)
    result = evaluate_design(args.model, design, _gait(args), _fixed(args), _ballscrew(args)).to_dict()
    payload = {key: result[key] for key in SUMMARY_FIELDS}
    if not result["feasible"]:
        payload["reason"] = result["reason"]
    payload |= {"model": args.model, "cadence": args.cadence, "body_mass_kg": args.body_mass_kg,
                "preload_n": result["preload_n"], "energy_j": result["energy_j"]}
    _emit(args, payload, f"{args.model}: {_summary_line(result)}")
    return 0


def cmd_optimize(args: argparse.Namespace) -> int:
    """`regenlab actuator optimize`: BBO (Table I) over Table II, cost (W18); the best design re-evaluated."""
    from .bbo import optimization_record

    settings = _validated(BboSettings, {"population": args.population, "generations": args.generations,
                                        "elites": args.elites, "mutation_probability": args.mutation_probability,
                                        "seed": args.seed, "selection": args.selection, "mutation": args.mutation},
                          {"population": "--population", "generations": "--generations", "elites": "--elites",
                           "mutation_probability": "--mutation-probability", "seed": "--seed"})
    fixed, ballscrew = _fixed(args), _ballscrew(args)
    _gait(args)  # the body mass and cadence checked with the options' names before the run
    record = optimization_record(args.model, args.cadence, args.body_mass_kg, settings, fixed, ballscrew)
    best = CrankSliderDesign(**record["best_design"])  # type: ignore[arg-type]
    _emit(args, record, f"{args.model}: best cost {record['best_cost_c']:.4f} C after {settings.generations} "
          f"generations × {settings.population}\n  {best}\n  {_summary_line(record['evaluation'])}")  # type: ignore[arg-type]
    return 0


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=ACTUATOR_MODELS, required=True, help="actuator model: (W4)–(W6), "
                        "(W7)–(W9) or (W10)–(W12)")
    parser.add_argument("--c-m", type=float, default=0.0, help="link length c of Fig 2 [m] (default 0, Table III)")
    parser.add_argument("--body-mass-kg", type=float, default=DEFAULT_BODY_MASS_KG,
                        help=f"body mass scaling Winter's per-kg knee moment (default {DEFAULT_BODY_MASS_KG:g} kg, "
                        "at which the basic model reproduces Table IV)")
    parser.add_argument("--cadence", choices=tuple(CADENCE_SOURCE_NAMES), default="fast",
                        help="Winter (1983) cadence average (default fast, as the paper)")
    parser.add_argument("--pitch-radius-m", type=float, help="ballscrew pitch radius of (W8) [m] (Coulomb model)")
    parser.add_argument("--preload-n", type=float, help="ballscrew preload F_P of (W8) [N] (Coulomb model; "
                        "default 10 %% of the peak axial force (W20))")
    parser.add_argument("--json", action="store_true", help="print JSON")


def register_actuator_commands(commands: argparse._SubParsersAction) -> None:
    """The `actuator` command group: evaluate and optimize (the crank-slider paper)."""
    actuator = commands.add_parser("actuator", help="crank-slider ballscrew actuator: evaluate a design, optimise (BBO)")
    group = actuator.add_subparsers(dest="actuator_command", required=True, metavar="ACTUATOR_COMMAND")

    evaluate = group.add_parser("evaluate", help="one design on one stride: charge, energies, tracking, force")
    labels = CrankSliderDesign.model_fields
    for field, option in DESIGN_OPTIONS.items():
        evaluate.add_argument(option, dest=field, type=float, required=True, help=labels[field].description)
    _common(evaluate)
    evaluate.set_defaults(run=cmd_evaluate)

    optimize = group.add_parser("optimize", help="BBO of the design over Table II (Table I settings)")
    defaults = BboSettings()
    optimize.add_argument("--population", type=int, default=defaults.population, help="population size (default 200)")
    optimize.add_argument("--generations", type=int, default=defaults.generations, help="generations (default 100)")
    optimize.add_argument("--elites", type=int, default=defaults.elites, help="elite individuals (default 2)")
    optimize.add_argument("--mutation-probability", type=float, default=defaults.mutation_probability,
                          help="mutation probability per generation, per habitat or per variable as --mutation says "
                          "(default 0.02)")
    optimize.add_argument("--selection", choices=BBO_SELECTIONS, default=defaults.selection,
                          help="survivor selection: generational (default, Table I's reading: elites replace the worst "
                          "offspring) or greedy (each habitat keeps the better of itself and its offspring: mealpy's)")
    optimize.add_argument("--mutation", choices=BBO_MUTATIONS, default=defaults.mutation,
                          help="mutation: per_habitat (default, Table I: one variable of a habitat redrawn) or "
                          "per_variable (each variable redrawn: mealpy's)")
    optimize.add_argument("--seed", type=int, default=defaults.seed, help="random seed (default 0)")
    _common(optimize)
    optimize.set_defaults(run=cmd_optimize)
