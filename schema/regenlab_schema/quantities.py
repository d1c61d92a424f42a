"""Physical bounds of every number a parameter set or API request carries, one per quantity.

Each alias below is a finite float restricted to the plausible range of one physical
quantity: wide enough for every built-in set (the dissertation's Tables 3.2, 4.1, 5.2, 5.3)
and every realistic prosthesis or bench, narrow enough that the core never meets a
denormal, an overflow or a division by zero on the way.  Models use them as field types
(`torque_constant_nm_per_a: TorqueConstantNmPerA = Field(0.0105, description=...)`), so a
range is written once, appears in the JSON Schema (`minimum`/`exclusiveMinimum`, `maximum`,
with the unit as `x-unit`) and is enforced by pydantic with a message naming the value and
the allowed range, e.g. ``1e+200 is outside the allowed range (0, 1] m``.  `bounds_of(alias)`
gives the range to code that checks a value outside a model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any, get_args

from pydantic import Field, ValidationError, ValidatorFunctionWrapHandler, WrapValidator
from pydantic_core import PydanticCustomError

from .metadata import UNIT

_RANGE_ERRORS = frozenset({"greater_than", "greater_than_equal", "less_than", "less_than_equal", "finite_number"})


@dataclass(frozen=True)
class Bounds:
    """A closed interval [low, high] of one quantity in `unit`, open at `low` when `low_open`."""

    low: float
    high: float
    unit: str
    low_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        return math.isfinite(value) and above and value <= self.high

    def __str__(self) -> str:
        unit = "" if self.unit == "1" else f" {self.unit}"
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]{unit}"

    def message(self, value: object) -> str:
        """What a value outside says: the range and the value."""
        return f"{value!r} is outside the allowed range {self}"

    def _validate(self, value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
        try:
            return handler(value)
        except ValidationError as error:
            if not {item["type"] for item in error.errors()} <= _RANGE_ERRORS:
                raise  # not a number at all: pydantic's own message says so
            raise PydanticCustomError("out_of_range", self.message(value)) from None

    def annotated(self) -> Any:
        """`Annotated[float, ...]`: the JSON Schema bounds, and their check with this message."""
        limits = {"gt" if self.low_open else "ge": self.low, "le": self.high}
        return Annotated[float, Field(allow_inf_nan=False, json_schema_extra={UNIT: self.unit}, **limits),
                         WrapValidator(self._validate)]


def bounds_of(alias: Any) -> Bounds:
    """The `Bounds` behind one of this module's aliases."""
    for item in get_args(alias)[1:]:
        if isinstance(item, WrapValidator) and isinstance(getattr(item.func, "__self__", None), Bounds):
            return item.func.__self__
    raise TypeError(f"{alias!r} is not a bounded quantity")


# --- motor and drive electronics (Tables 3.1, 3.2, 4.1, 5.2) ----------------------------

TorqueConstantNmPerA = Bounds(1e-4, 10.0, "N·m/A").annotated()  #: k; 0.1 mN·m/A micromotors to 10 N·m/A
WindingResistanceOhm = Bounds(1e-3, 100.0, "Ω").annotated()  #: R_W, R
InductanceH = Bounds(1e-7, 1.0, "H").annotated()  #: L; 0.1 µH to 1 H
SupplyVoltageV = Bounds(0.1, 1000.0, "V").annotated()  #: v_E
SeriesResistanceOhm = Bounds(0.0, 100.0, "Ω").annotated()  #: R_E of the supply
SwitchResistanceOhm = Bounds(0.0, 10.0, "Ω").annotated()  #: R_ON, R_D of the bridge
DiodeVoltageV = Bounds(0.0, 10.0, "V").annotated()  #: v_D
PwmFrequencyHz = Bounds(1.0, 10e6, "Hz").annotated()  #: 1/T_PWM
GearRatio = Bounds(0.01, 10_000.0, "1").annotated()  #: n, motor speed / output speed
DutyCycle = Bounds(0.0, 1.0, "1").annotated()  #: u
MotorSpeedRadS = Bounds(0.01, 1e5, "rad/s").annotated()  #: ω (or q̇ at the output): axis tops, design speed ω_D
CurrentA = Bounds(1e-3, 1000.0, "A").annotated()  #: a current range top
EmbeddedPowerW = Bounds(0.0, 100.0, "W").annotated()  #: electronics and sensors, continuous

# --- ECT transmission (5.2) and friction (5.1) ------------------------------------------

TransmissionAlpha0 = Bounds(-1000.0, 1000.0, "1").annotated()  #: α0 of n(θ) = α2θ² + α1θ + α0
TransmissionAlpha1PerRad = Bounds(-1000.0, 1000.0, "1/rad").annotated()  #: α1
TransmissionAlpha2PerRad2 = Bounds(-1000.0, 1000.0, "1/rad²").annotated()  #: α2
FrictionTorqueNm = Bounds(0.0, 10.0, "N·m").annotated()  #: Coulomb τ_C, τ_0
ViscousFrictionNmsRad = Bounds(0.0, 10.0, "N·m·s/rad").annotated()  #: b, B_0
FrictionCurrentSensitivityNmPerA = Bounds(0.0, 10.0, "N·m/A").annotated()  #: β

# --- leg (5.4) and patient --------------------------------------------------------------

SegmentMassKg = Bounds(0.1, 50.0, "kg").annotated()  #: shank + foot (prosthetic or not) of a patient up to 400 kg
InertiaKgM2 = Bounds(1e-4, 50.0, "kg·m²").annotated()  #: about a joint or shaft axis
ComDistanceM = Bounds(0.0, 1.0, "m", low_open=True).annotated()  #: knee axis to the shank + foot CoM
BodyMassKg = Bounds(10.0, 400.0, "kg").annotated()  #: a patient, child to heaviest
LegLengthM = Bounds(0.1, 5.0, "m/rad").annotated()  #: the walking-speed scale of section 5.5

# --- control laws (5.5)-(5.9), Table 5.3 ------------------------------------------------

AxialForceN = Bounds(0.0, 10_000.0, "N").annotated()  #: F0, F1; about 2.5 body weights of 400 kg
MptFractionOffset = Bounds(-10.0, 10.0, "1").annotated()  #: β0 of (5.5)
MptFractionPerSpeedSPerM = Bounds(-10.0, 10.0, "s/m").annotated()  #: β1 of (5.5)
DampingOffsetNmsRad = Bounds(-100.0, 100.0, "N·m·s/rad").annotated()  #: γ0 of (5.7), signed
DampingPerSpeed = Bounds(-100.0, 100.0, "(N·m·s/rad)/(m/s)").annotated()  #: γ1 of (5.7), signed
TerminalDampingPerSpeed = Bounds(0.0, 100.0, "(N·m·s/rad)/(m/s)").annotated()  #: δ_M of (5.9)
DampingNmsRad = Bounds(0.0, 100.0, "N·m·s/rad").annotated()  #: a commanded damping B ≥ 0
AngleOffsetRad = Bounds(-math.pi, math.pi, "rad").annotated()  #: δ0 of (5.9)
AnglePerSpeedRadPerMS = Bounds(-math.pi, math.pi, "rad/(m/s)").annotated()  #: δ1 of (5.9)
KneeFlexionRad = Bounds(0.0, math.pi, "rad", low_open=True).annotated()  #: a knee angle threshold, flexed
TimeConstantS = Bounds(1e-3, 10.0, "s").annotated()  #: a first-order rise

# --- damping-emulation bench (sections 4.2-4.4) -----------------------------------------

TorqueAmplitudeNm = Bounds(0.0, 100.0, "N·m").annotated()  #: a of the external a·sin(2πft)
ProportionalGainPerA = Bounds(0.0, 0.1, "1/A").annotated()  #: k_P, duty per ampere
IntegralGainPerAS = Bounds(0.0, 5000.0, "1/(A·s)").annotated()  #: k_I
FilterTimeConstantS = Bounds(1e-4, 0.1, "s").annotated()  #: T_F of the velocity filter
LoopDelayS = Bounds(0.0, 0.01, "s").annotated()  #: a digital-loop delay

# --- comparisons of stride groups (dissertation section 5.4) ----------------------------

SpeedBinWidthMS = Bounds(0.01, 2.0, "m/s").annotated()  #: width of a walking-speed bin; 2 m/s: one bin for all

# --- predictions on recorded strides ----------------------------------------------------

KneeVelocityLimitRadS = Bounds(0.0, 100.0, "rad/s", low_open=True).annotated()  #: a knee speed limit, |θ̇_K|
SwingDurationS = Bounds(0.05, 5.0, "s").annotated()  #: toe-off to heel strike of one stride

# --- optimal regeneration (dissertation Appendix I) -------------------------------------

HorizonS = Bounds(1e-3, 60.0, "s").annotated()  #: T, the fixed optimisation window of (5.15)
ShaftVelocityRadS = Bounds(-1e5, 1e5, "rad/s").annotated()  #: q̇ of (5.10)-(5.11), signed
ShaftAngleRad = Bounds(-1e4, 1e4, "rad").annotated()  #: q, signed
ExternalTorqueNm = Bounds(-1000.0, 1000.0, "N·m").annotated()  #: τ of (5.11), the backdriving effort, signed
PositionGoalWeight = Bounds(0.0, 1e6, "J/rad²").annotated()  #: σ1 of (5.21)
VelocityGoalWeight = Bounds(0.0, 1e6, "J·s²/rad²").annotated()  #: σ2 of (5.21)

# --- crank-slider ballscrew actuator (the crank-slider paper, Tables II-V) --------------

CapacitanceF = Bounds(0.0, 1e4, "F", low_open=True).annotated()  #: C of the supercapacitor
TorsionSpringNmRad = Bounds(0.0, 1e4, "N·m/rad").annotated()  #: K of the knee torsion spring
CrankLinkLengthM = Bounds(0.0, 1.0, "m", low_open=True).annotated()  #: a, d of Fig 2
CrankOffsetM = Bounds(0.0, 1.0, "m").annotated()  #: c of Fig 2 (0 in Table III)
MountAngleRad = Bounds(0.0, 2 * math.pi, "rad").annotated()  #: γ, ϕ_l of Fig 2
ScrewLeadMmPerRev = Bounds(0.0, 100.0, "mm/rev", low_open=True).annotated()  #: l, per revolution
CapacitorChargeC = Bounds(0.0, 1e6, "C").annotated()  #: q_C0
NutMassKg = Bounds(0.0, 50.0, "kg").annotated()  #: m, the ballnut
PitchRadiusM = Bounds(0.0, 0.1, "m", low_open=True).annotated()  #: R_pitch of (W8), the ball circle radius
FrictionCoefficient = Bounds(0.0, 1.0, "1").annotated()  #: μ of (W8)
ThreadAngleRad = Bounds(0.0, 1.5, "rad").annotated()  #: α of (W8) (45° for a ballscrew)
ScrewEfficiency = Bounds(0.01, 1.0, "1").annotated()  #: η_F of (W10)-(W12)
