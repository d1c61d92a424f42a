"""The job kinds a worker can run: one compute function per kind, typed parameters in, a JSON
result out, progress and cancellation through a `JobContext`.

`run` turns any attempt into a `JobOutcome`: the kind's result, a failure that names what is
wrong with the input (a log that does not read, a parameter out of range: another attempt
would fail the same way), or a cancellation.  Anything else propagates, and the service
counts it as a failed attempt that may be retried.  A new kind is a parameter model in
`regenlab_schema.jobs` and one entry in `KINDS`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import pydantic

from regenlab_core import LogFormatError, ParameterError
from regenlab_core.analysis import analyze
from regenlab_core.crank_slider.bbo import optimization_record
from regenlab_core.jsonable import finite_json
from regenlab_core.identify import IdentifyOptions, identification_record, identify
from regenlab_core.optimal.suggestion import recorded_cases, reference_cases, suggestion_record
from regenlab_core.predict import PredictionBasis, prediction_basis
from regenlab_schema import BboSettings
from regenlab_schema.jobs import (
    ACTUATOR_OPTIMIZE,
    ANALYZE_TRIAL,
    GATED_ANALYSIS,
    IDENTIFY,
    SUGGEST,
    ActuatorOptimizeParams,
    AnalyzeTrialParams,
    GatedAnalysisParams,
    IdentifyTrialParams,
    JobError,
    JobOutcome,
    JobSpec,
    SuggestParams,
)

from .storage import TrialStore, read_limits

BARRIER_POLL_S = 0.02


class JobCancelled(Exception):
    """The job's cancellation was requested; the attempt stops at this check."""


class JobContext(Protocol):
    """What a running attempt may ask of whoever runs it."""

    store: TrialStore

    def progress(self, percent: float, message: str) -> None:
        """Report how far the attempt is [%] and what it is doing."""

    def check_cancelled(self) -> None:
        """Raise JobCancelled when the job's cancellation was requested."""


@dataclass
class LocalContext:
    """An attempt run in this process (tools, tests): progress is recorded in `reported`, and
    `is_cancelled` says whether to stop."""

    store: TrialStore
    is_cancelled: Callable[[], bool] = lambda: False
    reported: list[tuple[float, str]] = field(default_factory=list)

    def progress(self, percent: float, message: str) -> None:
        self.reported.append((percent, message))

    def check_cancelled(self) -> None:
        if self.is_cancelled():
            raise JobCancelled()


def analyze_trial(params: AnalyzeTrialParams, context: JobContext) -> dict[str, Any]:
    """Per-stride energy accounting of one trial: `TrialAnalysisRecord` as JSON."""
    context.progress(5, "reading the log")
    context.check_cancelled()
    samples = context.store.samples(params.trial, read_limits(params.limits))
    context.progress(60, "analysing strides")
    context.check_cancelled()
    result = analyze(samples).to_dict()
    context.progress(90, "handing back the results")
    context.check_cancelled()
    return result


def identify_trial(params: IdentifyTrialParams, context: JobContext) -> dict[str, Any]:
    """The drive friction of (5.1) (and with `params.leg` the leg of (5.4)) from one trial's
    swings, with the profile the trial's analysis applies: `identification_record` as JSON."""
    context.progress(5, "reading the log")
    context.check_cancelled()
    samples = context.store.samples(params.trial, read_limits(params.limits))
    context.progress(30, "fitting the torque balance of the swings")
    context.check_cancelled()
    result = identification_record(identify(samples, options=IdentifyOptions(identify_leg=params.leg)),
                                   samples.device)
    context.progress(90, "handing back the identification")
    context.check_cancelled()
    return result


READING_SHARE_PERCENT = 10.0  #: of a suggestion's progress bar: reading and analysing its trials


def _recorded_basis(params: SuggestParams, context: JobContext) -> tuple[PredictionBasis, list[Any], list[Any]]:
    """Every trial's recorded strides as one basis (the first trial's device profile), and its cases."""
    swings, cases, refused, device = [], [], [], None
    for k, ref in enumerate(params.trials):
        context.progress(READING_SHARE_PERCENT * k / len(params.trials), f"reading and analysing {ref.filename}")
        context.check_cancelled()
        samples = context.store.samples(ref, read_limits(params.limits))
        strides = [stride.to_dict() for stride in analyze(samples).strides]
        basis = prediction_basis({"t_s": samples.t_s, **samples.signals}, strides, samples.device)
        found, not_cases = recorded_cases(basis, ref.filename)
        swings += basis.swings
        cases += found
        refused += not_cases
        device = device or samples.device
    assert device is not None
    return PredictionBasis(device=device, swings=tuple(swings)), cases, refused


def suggest(params: SuggestParams, context: JobContext) -> dict[str, Any]:
    """Control-law parameters fitted to the optimal swing (Appendix II, (5.23)–(5.30)) of the
    trials' recorded strides, or of the reference gait at each speed: `suggestion_record` as
    JSON.  Progress names the phase and the stride or speed being solved and its shooting residual."""
    start = READING_SHARE_PERCENT if params.trials else 0.0

    def progress(percent: float, message: str) -> None:
        context.check_cancelled()
        context.progress(start + (100.0 - start) * percent / 100.0, message)

    if params.trials:
        basis, cases, refused = _recorded_basis(params, context)
        return suggestion_record(cases, basis.device, params.current, basis=basis, refused=refused, progress=progress)
    return suggestion_record(reference_cases(params.speeds_m_s), params.device, params.current, progress=progress)
#: progress of an `actuator_optimize` run at its start and at the end of its last generation [%]
BBO_PROGRESS_START, BBO_PROGRESS_END = 2.0, 95.0


def actuator_optimize(params: ActuatorOptimizeParams, context: JobContext) -> dict[str, Any]:
    """BBO of a crank-slider design (Tables I–II, cost (W18)), progress and a cancellation check
    after every generation; the run's record (`optimization_record`) as JSON."""
    settings = BboSettings(population=params.population, generations=params.generations, elites=params.elites,
                           mutation_probability=params.mutation_probability, seed=params.seed,
                           selection=params.selection, mutation=params.mutation)

    def on_generation(generation: int, generations: int, best_cost_c: float) -> None:
        context.check_cancelled()
        share = generation / generations
        context.progress(BBO_PROGRESS_START + (BBO_PROGRESS_END - BBO_PROGRESS_START) * share,
                         f"generation {generation} of {generations}: best cost {best_cost_c:.6g} C")

    context.progress(1, f"BBO of the {params.model} model: {params.population} habitats × {params.generations} "
                     "generations")
    record = optimization_record(params.model, params.cadence, params.body_mass_kg, settings, params.fixed,
                                 params.ballscrew, on_generation)
    context.progress(98, "handing back the best designs")
    return finite_json(record)


def gated_analysis(params: GatedAnalysisParams, context: JobContext) -> dict[str, Any]:
    """`analyze_trial` once a file exists at the barrier path (tests only: a fault can be
    injected while the attempt provably runs, and the test decides when it goes on)."""
    context.progress(1, "waiting at the barrier")
    barrier = Path(params.barrier_path)
    while not barrier.exists():
        context.check_cancelled()
        time.sleep(BARRIER_POLL_S)
    return analyze_trial(params.analysis, context)


@dataclass(frozen=True)
class Kind:
    params: type[pydantic.BaseModel]
    compute: Callable[[Any, JobContext], dict[str, Any]]


KINDS: dict[str, Kind] = {
    ANALYZE_TRIAL: Kind(AnalyzeTrialParams, analyze_trial),
    GATED_ANALYSIS: Kind(GatedAnalysisParams, gated_analysis),
    IDENTIFY: Kind(IdentifyTrialParams, identify_trial),
    SUGGEST: Kind(SuggestParams, suggest),
    ACTUATOR_OPTIMIZE: Kind(ActuatorOptimizeParams, actuator_optimize),
}


def _failed(code: str, detail: str, **where: Any) -> JobOutcome:
    return JobOutcome(outcome="failed", error=JobError(code=code, detail=detail, where=where))


def run(spec: JobSpec, context: JobContext) -> JobOutcome:
    """One attempt of a job: its outcome (see the module docstring)."""
    kind = KINDS.get(spec.kind)
    if kind is None:
        return _failed("unknown_job_kind", f"no job kind {spec.kind!r}; this worker runs {', '.join(sorted(KINDS))}")
    try:
        params = kind.params.model_validate(spec.params)
    except pydantic.ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        return _failed("invalid_job_params", f"{spec.kind} parameter {where}: {first['msg']}", field=where)
    try:
        return JobOutcome(outcome="succeeded", result=kind.compute(params, context))
    except JobCancelled:
        return JobOutcome(outcome="cancelled")
    except LogFormatError as error:
        return _failed(error.code, str(error), **error.where)
    except ParameterError as error:
        return _failed("invalid_parameter", str(error), parameter=error.parameter)
