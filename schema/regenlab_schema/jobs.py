"""What the service and the worker pool say to each other about a job.

A job is a kind plus typed parameters, progress and an outcome.  The service (which owns the
database) resolves a job row into a `JobSpec` whose `params` are the kind's parameter model,
hands it to a worker, follows the `JobProgress` the worker reports, and stores the
`JobOutcome` it returns.  A worker needs none of the service's code: these models, the core
and its storage of blobs and decoded columns.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from .control import ControllerParams
from .crank_slider import ActuatorModelName, BallscrewFriction, BboMutation, BboSelection, CrankSliderFixed
from .device import DeviceProfile
from .metadata import labelled
from .quantities import BodyMassKg

ANALYZE_TRIAL = "analyze_trial"
GATED_ANALYSIS = "gated_analysis"  #: tests only: an analysis that first waits at a barrier
IDENTIFY = "identify"
SUGGEST = "suggest"
MAX_SUGGESTION_TRIALS = 10
MAX_SUGGESTION_SPEEDS = 5
ACTUATOR_OPTIMIZE = "actuator_optimize"
#: the largest BBO budget one job may ask for: population × (generations + 1) cost evaluations
#: (Table I's 200 × 101 is 20,200; this is ~3× that, a few seconds on one core)
MAX_BBO_EVALUATIONS = 60_400

JobOutcomeName = Literal["succeeded", "failed", "cancelled"]


class _Contract(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class TrialRef(_Contract):
    """One trial's log as a worker reads it: the blob, the name errors give it, and the device
    profile the analysis applies (None: the log's own `regenlab.device` record, else Table 5.2)."""

    blob_sha256: str = Field(pattern=r"^[0-9a-f]{64}$", description="Content address of the uploaded log")
    filename: str = Field(max_length=255, description="The name the log was uploaded under (named in errors)")
    device: DeviceProfile | None = Field(None, description="Device profile to apply instead of the log's own")


class ReadLimitsParams(_Contract):
    """The deployment's limits on reading one log (see `regenlab_core.logio.limits`)."""

    max_chunk_bytes: int = Field(ge=1, description="Uncompressed bytes one chunk may declare [bytes]")
    max_decompressed_bytes: int = Field(ge=1, description="Uncompressed bytes of all chunks of a log [bytes]")
    max_samples: int = Field(ge=1, description="Samples one log may hold")


class AnalyzeTrialParams(_Contract):
    """`analyze_trial`: per-stride energy accounting of one trial log."""

    trial: TrialRef
    limits: ReadLimitsParams


class IdentifyTrialParams(_Contract):
    """`identify`: the drive friction of (5.1), and with `leg` the shank's I and m·l of (5.4),
    identified from one trial log's swing phases (`regenlab_core.identify`), with the device
    profile the trial's analysis applies."""

    trial: TrialRef
    limits: ReadLimitsParams
    leg: bool = Field(False, description="Also identify the leg's inertia I and m·l of (5.4)")


class SuggestParams(_Contract):
    """`suggest`: control-law parameters fitted to the optimal swing of Appendix II
    (`regenlab_core.optimal.suggestion`), on the recorded strides of `trials` (each with the
    device profile its analysis applies; the first trial's profile is the one solved with) or,
    when none is given, on the reference gait at `speeds_m_s` with `device`."""

    trials: list[TrialRef] = Field(default_factory=list, max_length=MAX_SUGGESTION_TRIALS)
    limits: ReadLimitsParams
    speeds_m_s: list[float] = Field(default_factory=list, max_length=MAX_SUGGESTION_SPEEDS,
                                    description="Reference-gait walking speeds [m/s] (used when `trials` is empty)")
    device: DeviceProfile = Field(default_factory=DeviceProfile, description="Device profile of the reference gait")
    current: ControllerParams = Field(default_factory=ControllerParams,
                                      description="The parameters the suggestion is set beside")
class ActuatorOptimizeParams(_Contract):
    """`actuator_optimize`: BBO (Simon 2008, Table I) of a crank-slider design over Table II, cost
    (W18), on one stride of Winter's cadence average (`regenlab_core.crank_slider`).  The budget is
    bounded (`MAX_BBO_EVALUATIONS`) so that no job holds a worker for minutes."""

    model_config = ConfigDict(json_schema_extra=labelled(
        body_mass_kg=("body mass", "m_B"), population=("population", "P"), generations=("generations", "N"),
        elites=("elites", "n_e"), mutation_probability=("mutation probability", "p_m"), seed=("seed", "s")))

    model: ActuatorModelName = Field("basic", description="Actuator model: basic (W4)-(W6), coulomb (W7)-(W9) or "
                                     "efficiency (W10)-(W12)")
    cadence: Literal["slow", "natural", "fast"] = Field("fast", description="Winter (1983) cadence average")
    body_mass_kg: BodyMassKg = Field(75.0, description="Body mass scaling Winter's per-kg knee moment [kg] "
                                     "(75 kg reproduces Table IV)")
    population: int = Field(200, ge=4, le=400, description="Habitats per generation (Table I: 200)")
    generations: int = Field(100, ge=1, le=300, description="Generations (Table I: 100)")
    elites: int = Field(2, ge=0, le=20, description="Best habitats kept across generations (Table I: 2)")
    mutation_probability: float = Field(0.02, ge=0.0, le=1.0, description="Mutation probability per generation, per "
                                        "habitat or per variable as `mutation` says (Table I: 0.02 per habitat)")
    selection: BboSelection = Field("generational", description="Survivor selection: generational (Table I's reading) "
                                    "or greedy (each habitat keeps the better of itself and its offspring: mealpy's)")
    mutation: BboMutation = Field("per_habitat", description="Mutation scheme: per_habitat (Table I) or per_variable "
                                  "(mealpy's)")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="Seed of the random generator (same seed, same run)")
    fixed: CrankSliderFixed = Field(default_factory=CrankSliderFixed, description="Table III's fixed parameters")
    ballscrew: BallscrewFriction = Field(default_factory=BallscrewFriction,
                                         description="The ballscrew beyond its lead (W8), (W10)-(W12)")

    @field_validator("generations")
    @classmethod
    def _bounded_budget(cls, generations: int, info: ValidationInfo) -> int:
        population = info.data.get("population")
        if population is not None and population * (generations + 1) > MAX_BBO_EVALUATIONS:
            raise ValueError(f"population × (generations + 1) = {population * (generations + 1)} cost evaluations "
                             f"is more than the {MAX_BBO_EVALUATIONS} one run may take; lower population or generations")
        return generations

    @field_validator("elites")
    @classmethod
    def _fewer_elites_than_habitats(cls, elites: int, info: ValidationInfo) -> int:
        population = info.data.get("population")
        if population is not None and elites >= population:
            raise ValueError(f"elites ({elites}) must be fewer than the population ({population})")
        return elites


class GatedAnalysisParams(_Contract):
    """`gated_analysis` (tests only): waits until a file exists at `barrier_path`, then analyses,
    so that a test can interrupt a job at a known point without timing it."""

    analysis: AnalyzeTrialParams
    barrier_path: str = Field(min_length=1, description="The attempt waits until this file exists")


class JobSpec(_Contract):
    """One attempt of one job, as handed to a worker."""

    job_id: str
    kind: str
    lease_owner: str = Field(description="The attempt's token: progress and outcome carry it back")
    params: dict[str, Any] = Field(description="The kind's parameter model, as JSON")


class JobProgress(_Contract):
    """What a running attempt reports (carried by the worker pool's event stream)."""

    job_id: str
    lease_owner: str
    progress_percent: float = Field(ge=0, le=100)
    message: str = Field(max_length=500)


class JobError(_Contract):
    """Why an attempt failed: a stable code, a message a user can act on, where it happened."""

    code: str
    detail: str
    where: dict[str, Any] = Field(default_factory=dict)
    retry: bool = Field(False, description="True when another attempt may succeed (the input is not at fault)")


class JobOutcome(_Contract):
    """How an attempt ended, and its result (the kind's result record, as JSON)."""

    outcome: JobOutcomeName
    result: dict[str, Any] | None = None
    error: JobError | None = None
