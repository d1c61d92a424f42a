"""Switch-level simulation of passive PWM braking, dissertation section 3.3.1, Fig 3.3.

The RL circuit of Fig 3.3 (a) is integrated through individual PWM periods, independently of
the averaged closed form in `averaged` (only the element sums of Table 3.1, `SwitchingCircuit`,
are shared).  Each period starts with the low-side switches on
for t_P = u·T_PWM and then opens all switches for t_R = (1 − u)·T_PWM (Table 3.1):

* phase P (leads shorted):       L di/dt = −(R_W + 2R_ON)·i − v_EMF
* phase R (diodes conducting):   L di/dt = −(R_W + 2R_D + R_E)·i − (v_E + 2v_D)·sgn(i) − v_EMF
* phase N (diodes blocking):     i = 0, while |v_EMF| ≤ v_E + 2v_D (3.16)

Quantities are signed here: v_EMF = k·ω, and the current the circuit builds opposes the
velocity (i < 0 for ω > 0).  In phase R the diode pair carries the current in its present
direction, so the current can fall to zero but cannot change sign there: the zero crossing
is a terminal event, after which the open bridge either blocks (N) or, if |v_EMF| exceeds
the clamp, the other diode pair starts to conduct the current −sgn(v_EMF) drives.  The bridge
rectifies, so the supply is always charged by |i| in phase R.

Integration: `scipy.integrate.solve_ivp` (DOP853) segment by segment.  The switching instants
are segment ends; the current's zero crossing in phase R, and in phase N with a time-varying
speed the instant |v_EMF| reaches the clamp voltage, are located by solve_ivp events.  The
state is augmented with the quadratures of supply charge ∫|i|dt (phase R), mechanical energy
∫−k·ω·i dt, resistive heat ∫R·i² dt and motor charge ∫i dt, so per-period averages and the
energy balance come out of the same integration to its tolerance.  Runs start from i = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Callable

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError
from .averaged import SwitchingCircuit

FloatArray = npt.NDArray[np.float64]
SpeedInput = float | Callable[[float], float]

_RTOL = 1e-10
_ATOL_FRACTION = 1e-12
_MAX_SEGMENTS_PER_PHASE = 64


class Phase(IntEnum):
    """Equivalent circuit in effect (Fig 3.3 (b))."""

    SHORTED = 0  #: P: low-side switches on
    REGENERATING = 1  #: R: all switches off, diodes conducting into the supply
    OPEN = 2  #: N: all switches off, diodes blocking, i = 0

    @property
    def label(self) -> str:
        """The dissertation's letter for this behaviour: "P", "R" or "N"."""
        return "PRN"[self.value]


PHASE_LABELS = ("P", "R", "N")


@dataclass(frozen=True)
class PeriodAverages:
    """Per-PWM-period results, one entry per simulated period (arrays of equal length).

    Powers are averages over the period [W]: `mechanical_power_w` = ⟨−k·ω·i⟩ absorbed from the
    shaft, `resistive_loss_w` = ⟨R·i²⟩ in every resistance of the conducting path (R_W, R_ON,
    R_D, R_E), `diode_forward_loss_w` = ⟨2v_D·|i|⟩, `supply_power_w` = ⟨v_E·i_E⟩ into the
    supply's source (3.24).  `inductor_energy_change_j` is ½L(i_end² − i_start²).
    `zero_time_s` is the time into the period at which the current first reached zero in
    phase R (NaN when it did not).
    """

    start_s: FloatArray
    avg_current_a: FloatArray
    avg_supply_current_a: FloatArray
    start_current_a: FloatArray
    end_current_a: FloatArray
    mechanical_power_w: FloatArray
    resistive_loss_w: FloatArray
    diode_forward_loss_w: FloatArray
    supply_power_w: FloatArray
    inductor_energy_change_j: FloatArray
    zero_time_s: FloatArray

    def to_dict(self) -> dict[str, list[float]]:
        """Plain lists for JSON (NaN zero times become None)."""
        out = {name: getattr(self, name).tolist() for name in self.__dataclass_fields__}
        out["zero_time_s"] = [None if math.isnan(value) else value for value in self.zero_time_s]
        return out


@dataclass(frozen=True)
class SteadyState:
    """Averages over the whole periods after the periodic steady state was reached.

    `energy_residual_w` = mechanical − resistive − diode − supply − ΔE_L/Δt: zero to the
    integration tolerance (the circuit's energy balance).
    """

    first_period: int
    periods: int
    avg_current_a: float
    avg_supply_current_a: float
    mechanical_power_w: float
    resistive_loss_w: float
    diode_forward_loss_w: float
    supply_power_w: float
    energy_residual_w: float

    def to_dict(self) -> dict[str, float | int]:
        """Plain numbers for JSON."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


@dataclass(frozen=True)
class SwitchingRun:
    """A switch-level run: samples, per-period averages and, for constant speed, the steady state.

    Samples are taken at `samples_per_phase` points in every phase segment, both ends included,
    so each switching instant appears twice (end of one phase, start of the next) and the
    phase label and supply current step there.  `current_a` is signed (opposes ω);
    `supply_current_a` ≥ 0 is the current charging the supply (|i| in phase R, else 0).
    """

    duty: float
    pwm_period_s: float
    time_s: FloatArray
    current_a: FloatArray
    phase: npt.NDArray[np.int8]
    supply_current_a: FloatArray
    omega_rad_s: FloatArray
    periods: PeriodAverages
    steady_state: SteadyState | None

    @property
    def phase_labels(self) -> list[str]:
        """The phase of every sample as "P", "R" or "N"."""
        return [PHASE_LABELS[code] for code in self.phase]

    def to_dict(self, max_samples: int = 4000) -> dict[str, Any]:
        """JSON-ready data for plotting, samples decimated to at most `max_samples` (evenly
        spaced indices, first and last kept)."""
        if max_samples < 2:
            raise ParameterError("max_samples", "must be at least 2")
        count = self.time_s.size
        index = np.unique(np.linspace(0, count - 1, min(count, max_samples)).round().astype(np.int64))
        return {
            "duty": self.duty,
            "pwm_period_s": self.pwm_period_s,
            "time_s": self.time_s[index].tolist(),
            "current_a": self.current_a[index].tolist(),
            "phase": [PHASE_LABELS[code] for code in self.phase[index]],
            "supply_current_a": self.supply_current_a[index].tolist(),
            "omega_rad_s": self.omega_rad_s[index].tolist(),
            "periods": self.periods.to_dict(),
            "steady_state": None if self.steady_state is None else self.steady_state.to_dict(),
        }


@dataclass
class _Segment:
    """One integrated phase segment: samples and its quadratures."""

    phase: Phase
    time_s: FloatArray
    current_a: FloatArray
    supply_charge_c: float
    mechanical_j: float
    resistive_j: float
    motor_charge_c: float
    end_s: float
    end_current_a: float
    hit_zero: bool


class _Integrator:
    """Integrates the augmented state y = [i, ∫|i|dt (R only), ∫−kωi dt, ∫R·i² dt, ∫i dt]."""

    def __init__(self, circuit: SwitchingCircuit, speed: Callable[[float], float], scale_a: float,
                 samples_per_phase: int, speed_varies: bool) -> None:
        self.c = circuit
        self.speed = speed
        self.samples = samples_per_phase
        self.speed_varies = speed_varies
        charge = scale_a * circuit.pwm_period_s
        energy = scale_a * scale_a * circuit.shorted_resistance_ohm * circuit.pwm_period_s
        self.atol = _ATOL_FRACTION * np.array([scale_a, charge, energy, energy, charge])

    def emf_v(self, t_s: float) -> float:
        """v_EMF = k·ω(t)."""
        return self.c.torque_constant_nm_per_a * self.speed(t_s)

    def shorted(self, t0: float, t1: float, current: float) -> _Segment:
        """Phase P over [t0, t1]."""
        return self._integrate(Phase.SHORTED, t0, t1, current, self.c.shorted_resistance_ohm, 0.0, 0.0)

    def off(self, t0: float, t1: float, current: float) -> list[_Segment]:
        """All switches off over [t0, t1]: R while the diodes conduct, N while they block."""
        segments: list[_Segment] = []
        t = t0
        while t < t1:
            if len(segments) >= _MAX_SEGMENTS_PER_PHASE:
                raise RuntimeError("switch-level integration: diode conduction chatters within one off phase")
            emf = self.emf_v(t)
            if current == 0.0 and abs(emf) <= self.c.clamp_voltage_v:
                segment = self._blocked(t, t1)
            else:
                direction = math.copysign(1.0, current) if current != 0.0 else -math.copysign(1.0, emf)
                segment = self._integrate(Phase.REGENERATING, t, t1, current, self.c.regenerating_resistance_ohm,
                                          self.c.clamp_voltage_v * direction, direction)
            segments.append(segment)
            t, current = segment.end_s, segment.end_current_a
        return segments

    def _integrate(self, phase: Phase, t0: float, t1: float, current: float, resistance_ohm: float,
                   clamp_v: float, direction: float) -> _Segment:
        """di/dt + i/λ = f, (3.7) with λ and f of Table 3.1, signed; phase R stops at i = 0."""
        c, speed = self.c, self.speed

        def rhs(t: float, y: FloatArray) -> list[float]:
            i = y[0]
            emf = c.torque_constant_nm_per_a * speed(t)
            return [(-resistance_ohm * i - clamp_v - emf) / c.inductance_h, direction * i, -emf * i,
                    resistance_ohm * i * i, i]

        events = None
        if phase is Phase.REGENERATING:
            def reaches_zero(_t: float, y: FloatArray) -> float:
                return y[0]
            reaches_zero.terminal = True  # type: ignore[attr-defined]
            reaches_zero.direction = -direction  # type: ignore[attr-defined]
            events = [reaches_zero]
        solution = solve_ivp(rhs, (t0, t1), [current, 0.0, 0.0, 0.0, 0.0], method="DOP853", rtol=_RTOL,
                             atol=self.atol, events=events, dense_output=True)
        if not solution.success:  # pragma: no cover - DOP853 on a linear ODE does not fail
            raise RuntimeError(f"switch-level integration failed: {solution.message}")
        hit_zero = events is not None and solution.t_events[0].size > 0
        end_s = float(solution.t_events[0][0]) if hit_zero else t1
        end_state = solution.y_events[0][0] if hit_zero else solution.y[:, -1]
        times = np.linspace(t0, end_s, self.samples)
        currents = solution.sol(times)[0]
        end_current = 0.0 if hit_zero else float(end_state[0])
        currents[-1] = end_current
        return _Segment(phase, times, currents, float(end_state[1]), float(end_state[2]), float(end_state[3]),
                        float(end_state[4]), end_s, end_current, hit_zero)

    def _blocked(self, t0: float, t1: float) -> _Segment:
        """Phase N: i = 0; with a varying speed it ends when |v_EMF| reaches v_E + 2v_D (3.16)."""
        end_s = t1
        if self.speed_varies:
            def diodes_forward(t: float, _y: FloatArray) -> float:
                return abs(self.emf_v(t)) - self.c.clamp_voltage_v
            diodes_forward.terminal = True  # type: ignore[attr-defined]
            diodes_forward.direction = 1.0  # type: ignore[attr-defined]
            solution = solve_ivp(lambda _t, _y: [0.0], (t0, t1), [0.0], events=[diodes_forward],
                                 max_step=(t1 - t0) / 8)
            if solution.t_events[0].size:
                end_s = float(solution.t_events[0][0])
        times = np.linspace(t0, end_s, 2)
        return _Segment(Phase.OPEN, times, np.zeros(2), 0.0, 0.0, 0.0, 0.0, end_s, 0.0, False)


@dataclass
class _Recorder:
    """Collects segments and per-period sums."""

    circuit: SwitchingCircuit
    integrator: _Integrator
    times: list[FloatArray]
    currents: list[FloatArray]
    phases: list[npt.NDArray[np.int8]]
    supply: list[FloatArray]
    rows: list[dict[str, float]]
    peaks: list[float]

    def period(self, index: int, duty: float, current: float) -> float:
        """Integrates period `index` from `current`; records it and returns the end current."""
        c = self.circuit
        t0 = index * c.pwm_period_s
        t_switch = t0 + duty * c.pwm_period_s
        t1 = (index + 1) * c.pwm_period_s
        segments: list[_Segment] = []
        start = current
        if duty > 0.0:
            segments.append(self.integrator.shorted(t0, t_switch, current))
            current = segments[-1].end_current_a
        if duty < 1.0:
            segments.extend(self.integrator.off(t_switch, t1, current))
            current = segments[-1].end_current_a
        self._store(segments)
        zero = next((s.end_s - t0 for s in segments if s.hit_zero), math.nan)
        supply_q = sum(s.supply_charge_c for s in segments)
        period = c.pwm_period_s
        self.rows.append({
            "start_s": t0,
            "avg_current_a": sum(s.motor_charge_c for s in segments) / period,
            "avg_supply_current_a": supply_q / period,
            "start_current_a": start,
            "end_current_a": current,
            "mechanical_power_w": sum(s.mechanical_j for s in segments) / period,
            "resistive_loss_w": sum(s.resistive_j for s in segments) / period,
            "diode_forward_loss_w": (c.clamp_voltage_v - c.supply_voltage_v) * supply_q / period,  # 2·v_D
            "supply_power_w": c.supply_voltage_v * supply_q / period,
            "inductor_energy_change_j": 0.5 * c.inductance_h * (current * current - start * start),
            "zero_time_s": zero,
        })
        self.peaks.append(max(float(np.max(np.abs(s.current_a))) for s in segments))
        return current

    def _store(self, segments: list[_Segment]) -> None:
        for s in segments:
            self.times.append(s.time_s)
            self.currents.append(s.current_a)
            self.phases.append(np.full(s.time_s.size, s.phase.value, dtype=np.int8))
            self.supply.append(np.abs(s.current_a) if s.phase is Phase.REGENERATING else np.zeros(s.time_s.size))

    def averages(self) -> PeriodAverages:
        """The per-period table as arrays."""
        return PeriodAverages(**{name: np.array([row[name] for row in self.rows], dtype=np.float64)
                                 for name in PeriodAverages.__dataclass_fields__})


def _checked(u: float, params: PwmDriveParams, samples_per_phase: int) -> None:
    if not (math.isfinite(u) and 0.0 <= u <= 1.0):
        raise ParameterError("u", "duty cycle must be finite and within [0, 1]")
    if samples_per_phase < 2:
        raise ParameterError("samples_per_phase", "must be at least 2")
    if not isinstance(params, PwmDriveParams):
        raise ParameterError("params", "must be a PwmDriveParams parameter set")


def _speed_function(omega_rad_s: SpeedInput) -> tuple[Callable[[float], float], bool]:
    if callable(omega_rad_s):
        return omega_rad_s, True
    speed = float(omega_rad_s)
    if not math.isfinite(speed):
        raise ParameterError("omega_rad_s", "motor speed must be finite")
    return (lambda _t: speed), False


def _recorder(params: PwmDriveParams, speed: Callable[[float], float], varies: bool, horizon_s: float,
              samples_per_phase: int) -> _Recorder:
    circuit = SwitchingCircuit.from_params(params)
    probe = np.linspace(0.0, horizon_s, 65) if varies else np.zeros(1)
    peak_emf = max(max(abs(speed(float(t))) for t in probe) * circuit.torque_constant_nm_per_a, circuit.clamp_voltage_v)
    scale_a = peak_emf / circuit.shorted_resistance_ohm
    integrator = _Integrator(circuit, speed, scale_a, samples_per_phase, varies)
    return _Recorder(circuit, integrator, [], [], [], [], [], [])


def _run(u: float, recorder: _Recorder, steady: SteadyState | None) -> SwitchingRun:
    speed = recorder.integrator.speed
    time_s = np.concatenate(recorder.times)
    return SwitchingRun(
        duty=u,
        pwm_period_s=recorder.circuit.pwm_period_s,
        time_s=time_s,
        current_a=np.concatenate(recorder.currents),
        phase=np.concatenate(recorder.phases),
        supply_current_a=np.concatenate(recorder.supply),
        omega_rad_s=np.array([speed(float(t)) for t in time_s]) if recorder.integrator.speed_varies
        else np.full(time_s.size, speed(0.0)),
        periods=recorder.averages(),
        steady_state=steady,
    )


def simulate_periods(u: float, omega_rad_s: SpeedInput, params: PwmDriveParams, periods: int, *,
                     samples_per_phase: int = 8) -> SwitchingRun:
    """Integrate the circuit of Fig 3.3 for `periods` PWM periods from i = 0 at duty cycle u,
    with motor speed ω [rad/s] constant or given as a function ω(t) of the time since the run's
    start [s] (section 3.3.1, Table 3.1 behaviours P, R, N; signed).  No steady state is
    reported."""
    _checked(u, params, samples_per_phase)
    if periods < 1:
        raise ParameterError("periods", "must be at least 1")
    speed, varies = _speed_function(omega_rad_s)
    recorder = _recorder(params, speed, varies, periods * params.pwm_period_s, samples_per_phase)
    current = 0.0
    for index in range(periods):
        current = recorder.period(index, u, current)
    return _run(u, recorder, None)


def simulate_steady_state(u: float, omega_rad_s: float, params: PwmDriveParams, *, tolerance: float = 1e-9,
                          max_periods: int = 5000, averaging_periods: int = 4,
                          samples_per_phase: int = 8) -> SwitchingRun:
    """Integrate the circuit of Fig 3.3 at constant speed ω [rad/s] and duty cycle u from i = 0,
    period by period, until the periodic steady state (section 3.3.1: the state that (3.13)
    describes in closed form), then average `averaging_periods` further whole periods.

    Steady state: two successive periods whose end currents and average currents differ by
    less than `tolerance` × the larger of their peak |i|.  Raises ParameterError("max_periods") if it
    is not reached within `max_periods` periods.
    """
    _checked(u, params, samples_per_phase)
    if not (0.0 < tolerance < 1.0):
        raise ParameterError("tolerance", "must be within (0, 1)")
    if averaging_periods < 1:
        raise ParameterError("averaging_periods", "must be at least 1")
    if max_periods < 2:
        raise ParameterError("max_periods", "must be at least 2")
    speed, varies = _speed_function(omega_rad_s)
    if varies:
        raise ParameterError("omega_rad_s", "a periodic steady state needs a constant speed; use simulate_periods")
    recorder = _recorder(params, speed, False, 0.0, samples_per_phase)
    current, index = 0.0, 0
    while True:
        current = recorder.period(index, u, current)
        index += 1
        if index >= 2 and _settled(recorder, tolerance):
            break
        if index >= max_periods:
            raise ParameterError("max_periods", f"no periodic steady state within {max_periods} periods")
    first = index
    for _ in range(averaging_periods):
        current = recorder.period(index, u, current)
        index += 1
    return _run(u, recorder, _steady(recorder, first))


def _settled(recorder: _Recorder, tolerance: float) -> bool:
    """Two successive periods agree in end current and average current to `tolerance` × peak |i|."""
    last, previous = recorder.rows[-1], recorder.rows[-2]
    limit = tolerance * max(recorder.peaks[-2:])
    return (abs(last["end_current_a"] - previous["end_current_a"]) <= limit
            and abs(last["avg_current_a"] - previous["avg_current_a"]) <= limit)


def _steady(recorder: _Recorder, first: int) -> SteadyState:
    """Means over the periods from `first` on, and the energy balance residual over them."""
    window = recorder.rows[first:]

    def mean(name: str) -> float:
        return float(np.mean([row[name] for row in window]))

    total_s = len(window) * recorder.circuit.pwm_period_s
    stored_w = sum(row["inductor_energy_change_j"] for row in window) / total_s
    residual = (mean("mechanical_power_w") - mean("resistive_loss_w") - mean("diode_forward_loss_w")
                - mean("supply_power_w") - stored_w)
    return SteadyState(
        first_period=first,
        periods=len(window),
        avg_current_a=mean("avg_current_a"),
        avg_supply_current_a=mean("avg_supply_current_a"),
        mechanical_power_w=mean("mechanical_power_w"),
        resistive_loss_w=mean("resistive_loss_w"),
        diode_forward_loss_w=mean("diode_forward_loss_w"),
        supply_power_w=mean("supply_power_w"),
        energy_residual_w=float(residual),
    )
