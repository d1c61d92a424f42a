"""Reference able-bodied gait for swing simulation, from RegenLab's own parametric fit.

`data/reference_gait_fit.json` is written by ``tools/fit_reference_gait.py`` from Winter's
published data (2009 Appendix A Table A.1 raw markers of one stride; Winter 1983 slow /
natural / fast cadence averages).  It holds periodic Fourier series over the gait cycle,
phase u = t / T from heel strike (u = 0) to the next heel strike (u = 1).

Speed -> stride time (documented relation, continuous, decreasing):
  * w <= 1.325 m/s (Winter natural: 1.325 m/s, 1.143 s):  T = 1.143·(1.325 / w)^½,
    i.e. stride length ∝ √w (Grieve & Gear 1966).  It puts Winter's slow cadence
    (1.417 s) at 0.86 m/s; 0.8 / 1.0 / 1.2 m/s give 1.47 / 1.32 / 1.20 s.
  * 1.325 < w < 1.43 m/s: linear between the natural anchor and Appendix A (1.43 m/s, 0.987 s).
  * w >= 1.43 m/s: T = 0.987·(1.43 / w)^½ (the same √w law from the Appendix A anchor).

Shape at stride time T: the Appendix A curves plus the change of Winter's cadence-averaged
curves between cadence T and fast cadence (T = 0.987 s, the Appendix A cadence), the cadence
curves being interpolated linearly in stride time and held at the nearest cadence outside
0.987–1.417 s.  The thigh angle takes the change of the hip angle (trunk tilt assumed the
same at all cadences), the knee angle the change of the knee angle.  The knee joint position
is the Appendix A hip trajectory plus the Appendix A hip->knee vector rotated by that thigh
angle change; its acceleration in phase is then time-scaled: d²/dt² = (1/T)²·d²/du², so at
equal shape accelerations scale with (T_ref / T)².
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import ParameterError

FloatArray = npt.NDArray[np.float64]

FIT_RESOURCE = "reference_gait_fit.json"
MIN_SPEED_M_S = 0.6
MAX_SPEED_M_S = 1.6


@dataclass(frozen=True)
class FourierSeries:
    """f(u) = a0 + Σ_k a_k·cos(2πku) + b_k·sin(2πku), u the gait-cycle phase (period 1)."""

    a0: float
    cos: FloatArray
    sin: FloatArray

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "FourierSeries":
        return cls(float(data["a0"]), np.asarray(data["cos"], dtype=np.float64), np.asarray(data["sin"], dtype=np.float64))

    def to_json(self) -> dict[str, Any]:
        return {"a0": self.a0, "cos": [float(c) for c in self.cos], "sin": [float(s) for s in self.sin]}

    def __add__(self, other: "FourierSeries") -> "FourierSeries":
        return FourierSeries(self.a0 + other.a0, self.cos + other.cos, self.sin + other.sin)

    def scaled(self, factor: float) -> "FourierSeries":
        return FourierSeries(self.a0 * factor, self.cos * factor, self.sin * factor)

    def evaluate(self, phase: npt.ArrayLike, derivative: int = 0) -> FloatArray:
        """Value, or d^derivative/du^derivative, at phase u (any shape)."""
        u = np.asarray(phase, dtype=np.float64)
        k = np.arange(1, self.cos.size + 1, dtype=np.float64)
        omega = 2.0 * np.pi * k
        arg = np.multiply.outer(u, omega)
        # d^m/du^m of (a cos + b sin) = ω^m·(a cos(x + mπ/2) + b sin(x + mπ/2))
        shift = derivative * np.pi / 2.0
        terms = (self.cos * np.cos(arg + shift) + self.sin * np.sin(arg + shift)) * omega**derivative
        value = terms.sum(axis=-1)
        return value + self.a0 if derivative == 0 else value

    @classmethod
    def fit_samples(cls, values: npt.ArrayLike, harmonics: int) -> "FourierSeries":
        """Truncated series through `values` sampled uniformly over one period (u = j/M)."""
        v = np.asarray(values, dtype=np.float64)
        spectrum = np.fft.rfft(v) / v.size
        return cls(
            float(spectrum[0].real),
            2.0 * spectrum[1 : harmonics + 1].real.copy(),
            -2.0 * spectrum[1 : harmonics + 1].imag.copy(),
        )


@dataclass(frozen=True)
class ReferenceStride:
    """One stride, heel strike to heel strike, on a uniform grid (SI units, DESIGN conventions)."""

    walking_speed_m_s: float
    stride_duration_s: float
    toe_off_s: float  # toe-off time after heel strike
    t_s: FloatArray  # from 0 (heel strike) to stride_duration_s
    thigh_angle_rad: FloatArray
    thigh_velocity_rad_s: FloatArray
    knee_angle_rad: FloatArray  # able-bodied nominal knee angle (comparison / initial conditions)
    knee_velocity_rad_s: FloatArray
    knee_accel_x_m_s2: FloatArray  # knee joint sagittal acceleration, x forward
    knee_accel_y_m_s2: FloatArray  # y up

    @property
    def toe_off_index(self) -> int:
        return int(np.searchsorted(self.t_s, self.toe_off_s - 1e-9))


@dataclass(frozen=True)
class CadenceAverage:
    """One of Winter's (1983) cadence-averaged strides as fitted: name as in the source
    ("slow", "normal", "fast"), knee angle flexion positive, net knee moment extensor positive per kg."""

    name: str
    stride_duration_s: float
    hip_angle_rad: FourierSeries
    knee_angle_rad: FourierSeries
    knee_moment_nm_per_kg: FourierSeries


@dataclass(frozen=True)
class GaitFit:
    """The parsed contents of the fit file."""

    provenance: str
    harmonics: int
    appendix_stride_s: float
    appendix_speed_m_s: float
    natural_speed_m_s: float
    series: dict[str, FourierSeries]  # Appendix A: thigh/knee angle, hip/knee marker x (periodic part), y
    cadences: tuple[CadenceAverage, ...]  # ordered by stride duration, fastest first
    toe_off_fraction: dict[str, float]  # "appendix_a", "natural"

    @property
    def natural_stride_s(self) -> float:
        return self.cadences[1].stride_duration_s

    def cadence(self, name: str) -> CadenceAverage:
        """The cadence average called `name` ("slow", "normal" or "fast")."""
        for average in self.cadences:
            if average.name == name:
                return average
        raise ParameterError("cadence", f"{name!r} is not one of {', '.join(c.name for c in self.cadences)}")


def parse_fit(data: dict[str, Any]) -> GaitFit:
    """Build a `GaitFit` from the JSON document written by tools/fit_reference_gait.py."""
    cadences = tuple(
        sorted(
            (
                CadenceAverage(
                    name,
                    float(c["stride_duration_s"]),
                    FourierSeries.from_json(c["hip_angle_rad"]),
                    FourierSeries.from_json(c["knee_angle_rad"]),
                    FourierSeries.from_json(c["knee_moment_nm_per_kg"]),
                )
                for name, c in data["cadence"].items()
            ),
            key=lambda c: c.stride_duration_s,
        )
    )
    appendix = data["appendix_a"]
    return GaitFit(
        provenance=str(data["provenance"]),
        harmonics=int(data["harmonics"]),
        appendix_stride_s=float(appendix["stride_duration_s"]),
        appendix_speed_m_s=float(appendix["walking_speed_m_s"]),
        natural_speed_m_s=float(data["natural_walking_speed_m_s"]),
        series={name: FourierSeries.from_json(s) for name, s in appendix["series"].items()},
        cadences=cadences,
        toe_off_fraction={k: float(v) for k, v in data["toe_off_fraction"].items()},
    )


@lru_cache(maxsize=1)
def load_fit() -> GaitFit:
    """The fit shipped with RegenLab (worker/regenlab_core/data/reference_gait_fit.json)."""
    text = resources.files("regenlab_core").joinpath("data", FIT_RESOURCE).read_text(encoding="utf-8")
    return parse_fit(json.loads(text))


def stride_duration_s(walking_speed_m_s: float, fit: GaitFit | None = None) -> float:
    """Stride time for a walking speed by the piecewise √w relation of the module docstring."""
    fit = fit or load_fit()
    w = _checked_speed(walking_speed_m_s)
    w_nat, t_nat = fit.natural_speed_m_s, fit.natural_stride_s
    w_app, t_app = fit.appendix_speed_m_s, fit.appendix_stride_s
    if w <= w_nat:
        return t_nat * (w_nat / w) ** 0.5
    if w >= w_app:
        return t_app * (w_app / w) ** 0.5
    return t_nat + (t_app - t_nat) * (w - w_nat) / (w_app - w_nat)


def toe_off_fraction(stride_s: float, fit: GaitFit | None = None) -> float:
    """Stance fraction: linear in stride time through Appendix A (60.9 %) and Winter natural
    cadence (vertical GRF below 0.03 body weights), limited to 55–68 %."""
    fit = fit or load_fit()
    t_app, t_nat = fit.appendix_stride_s, fit.natural_stride_s
    f_app, f_nat = fit.toe_off_fraction["appendix_a"], fit.toe_off_fraction["natural"]
    return float(np.clip(f_app + (f_nat - f_app) * (stride_s - t_app) / (t_nat - t_app), 0.55, 0.68))


def _checked_speed(walking_speed_m_s: float) -> float:
    w = float(walking_speed_m_s)
    if not (MIN_SPEED_M_S - 1e-12 <= w <= MAX_SPEED_M_S + 1e-12):
        raise ParameterError(
            "walking_speed_m_s", f"{w:g} m/s is outside the reference gait range {MIN_SPEED_M_S}–{MAX_SPEED_M_S} m/s"
        )
    return w


def _cadence_change(stride_s: float, fit: GaitFit) -> tuple[FourierSeries, FourierSeries]:
    """(Δ hip, Δ knee) between the cadence curves at `stride_s` and at fast cadence."""
    durations = [c.stride_duration_s for c in fit.cadences]
    t = float(np.clip(stride_s, durations[0], durations[-1]))
    j = int(np.clip(np.searchsorted(durations, t) - 1, 0, len(durations) - 2))
    lo, hi = fit.cadences[j], fit.cadences[j + 1]
    s = (t - lo.stride_duration_s) / (hi.stride_duration_s - lo.stride_duration_s)
    fast = fit.cadences[0]
    hip = lo.hip_angle_rad.scaled(1 - s) + hi.hip_angle_rad.scaled(s) + fast.hip_angle_rad.scaled(-1.0)
    knee = lo.knee_angle_rad.scaled(1 - s) + hi.knee_angle_rad.scaled(s) + fast.knee_angle_rad.scaled(-1.0)
    return hip, knee


def _knee_position_series(thigh_change: FourierSeries, fit: GaitFit, samples: int = 512) -> tuple[FourierSeries, FourierSeries]:
    """Periodic part of the knee joint position [m] in phase: hip + hip->knee vector rotated by Δθ_T."""
    u = np.arange(samples) / samples
    hip_x, hip_y = fit.series["hip_x_m"].evaluate(u), fit.series["hip_y_m"].evaluate(u)
    rx = fit.series["knee_x_m"].evaluate(u) - hip_x
    ry = fit.series["knee_y_m"].evaluate(u) - hip_y
    d = thigh_change.evaluate(u)
    # thigh angle from the downward vertical, forward positive: +Δ rotates (x fwd, y up) counter-clockwise
    knee_x = hip_x + rx * np.cos(d) - ry * np.sin(d)
    knee_y = hip_y + rx * np.sin(d) + ry * np.cos(d)
    return FourierSeries.fit_samples(knee_x, fit.harmonics), FourierSeries.fit_samples(knee_y, fit.harmonics)


def reference_stride(walking_speed_m_s: float, *, sample_rate_hz: float = 1000.0) -> ReferenceStride:
    """One reference stride (heel strike to heel strike) at a walking speed of 0.6–1.6 m/s."""
    if sample_rate_hz <= 0:
        raise ParameterError("sample_rate_hz", "must be positive")
    fit = load_fit()
    w = _checked_speed(walking_speed_m_s)
    period = stride_duration_s(w, fit)
    n = int(round(period * sample_rate_hz)) + 1
    t = np.linspace(0.0, period, n)
    u = t / period
    d_hip, d_knee = _cadence_change(period, fit)
    thigh = fit.series["thigh_angle_rad"] + d_hip
    knee = fit.series["knee_angle_rad"] + d_knee
    knee_x, knee_y = _knee_position_series(d_hip, fit)
    return ReferenceStride(
        walking_speed_m_s=w,
        stride_duration_s=period,
        toe_off_s=toe_off_fraction(period, fit) * period,
        t_s=t,
        thigh_angle_rad=thigh.evaluate(u),
        thigh_velocity_rad_s=thigh.evaluate(u, 1) / period,
        knee_angle_rad=knee.evaluate(u),
        knee_velocity_rad_s=knee.evaluate(u, 1) / period,
        knee_accel_x_m_s2=knee_x.evaluate(u, 2) / period**2,
        knee_accel_y_m_s2=knee_y.evaluate(u, 2) / period**2,
    )
