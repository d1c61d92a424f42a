"""Drive friction (and optionally the shank's inertia) identified from a trial's swing phases.

Inverse dynamics of the swing model (5.4) against the joint torque (5.1): in swing the knee
torque the shank's motion implies, τ_K = −I·θ̈_S − m·l·P with P = ẍ_K·cos θ_S + (ÿ_K + g)·sin θ_S,
equals n(θ_K)·k·i − F, where the friction of (5.1) carried to the knee (section 5.2.1) is

    F = r²·θ̇_K·b + r·sgn θ̇_K·τ_C + r·|i|·sgn θ̇_K·β,   r = 1 (knee frame) or n(θ_K)/N_LG (lead screw).

So n·k·i + I·θ̈_S + m·l·P = F is linear in (b, τ_C, β) and, with the leg unknown too, in (I, m·l).
Only the product m·l is identifiable (gravity and the pivot's acceleration enter through it
alone); the mass stays the profile's and l = (m·l)/m.  The motor torque n·k·i is the only
absolute scale: without current no leg parameter can be told from a friction one.

From a log: θ̈_S is the five-point derivative of the logged shank velocity, and the whole
balance (every column) is then smoothed by one Savitzky–Golay filter per stride, the same
linear filter on both sides, so smoothing biases nothing where (5.4) holds; |i| of the β term is
the current times its neighbours' sign (`unbiased_current_magnitude`), so the current's noise enters
linearly too.  The knee joint's acceleration (ẍ_K, ÿ_K) is not in the log contract: it is the
reference gait's at the stride's walking speed, timed from the heel strike (the assumption the
swing simulator and the trial generator make); the heel strike is placed up to two samples before the load's F0 crossing, by
the smallest residual.  A sample is used only when its whole filter window lies in swing
(`SwingRejection` says what is left out and why).  The fit is scipy's robust least squares
(soft-L1 loss) with a stride-clustered sandwich covariance, so the 95 % intervals hold with
residuals correlated within a stride.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import ValidationError
from scipy.ndimage import binary_erosion, convolve1d
from scipy.optimize import least_squares
from scipy.signal import savgol_filter
from scipy.stats import t as student_t

from regenlab_schema import DeviceProfile, DriveParams, LegParams

from . import drive as drive_model
from .errors import LogFormatError, ParameterError
from .gait import GaitParams, segment_strides
from .leg import STANDARD_GRAVITY_M_S2
from .reference_gait import MAX_SPEED_M_S, MIN_SPEED_M_S, reference_stride
from .samples import TrialSamples
from .strides import walking_speeds

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

FRICTION_FIELDS = ("viscous_friction_nms_rad", "coulomb_friction_nm", "friction_current_sensitivity_nm_per_a")
LEG_FIELDS = ("inertia_about_knee_kg_m2", "mass_com_distance_kg_m")
NEEDED_CHANNELS = ("knee_angle_rad", "knee_velocity_rad_s", "shank_angle_rad", "shank_velocity_rad_s",
                   "motor_current_a", "axial_force_n")


@dataclass(frozen=True)
class IdentifyOptions:
    """What the identification uses and leaves out (SI)."""

    identify_leg: bool = False
    """Also identify I and m·l of (5.4) (else the profile's leg is taken as known)."""
    min_knee_speed_rad_s: float = 0.3
    """|θ̇_K| below this: sgn θ̇_K of (5.1) is ill-defined (peak flexion, the stop)."""
    extension_margin_rad: float = 0.05
    """θ_K below this: the knee is at or near its extension stop, whose torque (5.1) lacks."""
    toe_off_guard_s: float = 0.02
    """Swing starts this long after the detected toe-off (the foot may still touch the ground)."""
    smoothing_window_s: float = 0.06
    """Savitzky–Golay window of the torque balance (rounded to an odd number of samples)."""
    smoothing_polyorder: int = 3
    max_heel_strike_lead_samples: float = 2.0
    """The heel strike is searched up to this many samples before the load's F0 crossing."""
    min_samples_per_stride: int = 20
    gait: GaitParams = field(default_factory=GaitParams)

    def __post_init__(self) -> None:
        for name in ("min_knee_speed_rad_s", "extension_margin_rad", "toe_off_guard_s", "smoothing_window_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f"must be a finite number >= 0, got {value!r}")
        if not 1 <= self.smoothing_polyorder <= 5:
            raise ParameterError("smoothing_polyorder", f"must be within 1–5, got {self.smoothing_polyorder}")


@dataclass(frozen=True)
class SwingSamples:
    """What the torque balance needs per sample: (5.1)'s inputs, (5.4)'s shank state and the knee
    joint's acceleration; `stride` numbers the sample's stride (the cluster of the covariance)."""

    stride: IntArray
    knee_angle_rad: FloatArray
    knee_velocity_rad_s: FloatArray
    motor_current_a: FloatArray
    shank_angle_rad: FloatArray
    shank_accel_rad_s2: FloatArray
    knee_accel_x_m_s2: FloatArray
    knee_accel_y_m_s2: FloatArray


@dataclass(frozen=True)
class BalanceTerms:
    """The columns of n·k·i + I·θ̈_S + m·l·P = F per sample [N·m, or N·m per unit parameter]."""

    motor_nm: FloatArray  # n·k·i
    shank_accel_rad_s2: FloatArray  # θ̈_S (times I)
    pivot_m_s2: FloatArray  # P = ẍ_K·cos θ_S + (ÿ_K + g)·sin θ_S (times m·l)
    friction: FloatArray  # (n, 3): r²·θ̇_K, r·sgn θ̇_K, r·|i|·sgn θ̇_K (times b, τ_C, β)

    def select(self, mask: npt.NDArray[np.bool_]) -> "BalanceTerms":
        return BalanceTerms(self.motor_nm[mask], self.shank_accel_rad_s2[mask], self.pivot_m_s2[mask], self.friction[mask])


@dataclass(frozen=True)
class FitResult:
    """A robust fit of the torque balance: parameters by name, their 95 % intervals, fit quality."""

    values: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    r2: float
    rms_residual_nm: float
    implied_friction_nm: FloatArray  # F from (5.4) and n·k·i (with the fitted leg if identified)
    modelled_friction_nm: FloatArray  # F of (5.1) with the fitted friction
    clusters: int


@dataclass(frozen=True)
class StrideRejection:
    index: int
    t_start_s: float
    reason: str


@dataclass(frozen=True)
class Identification:
    """The identified profile (the given one with the friction of (5.1), and with `identify_leg`
    the leg of (5.4), replaced), the intervals and fit quality, and what was left out."""

    device: DeviceProfile
    fit: FitResult
    strides_used: int
    strides_rejected: tuple[StrideRejection, ...]
    samples_used: int
    samples_rejected: dict[str, int]
    heel_strike_lead_s: float
    t_s: FloatArray
    warnings: tuple[str, ...] = ()

    def to_dict(self, *, series: bool = False) -> dict[str, Any]:
        """The `regenlab identify --json` record; `series` adds the implied and modelled torque."""
        out: dict[str, Any] = {"drive": self.device.drive.model_dump(mode="json")}
        if "inertia_about_knee_kg_m2" in self.fit.values:
            out["leg"] = self.device.leg.model_dump(mode="json")
        out |= {
            "ci95": {name: list(bounds) for name, bounds in self.fit.ci95.items()},
            "r2": self.fit.r2,
            "rms_residual_nm": self.fit.rms_residual_nm,
            "strides_used": self.strides_used,
            "strides_rejected": [vars(rejection) for rejection in self.strides_rejected],
            "samples_used": self.samples_used,
            "samples_rejected": dict(self.samples_rejected),
            "heel_strike_lead_s": self.heel_strike_lead_s,
            "friction_frame": self.device.drive.friction_frame,
            "estimates": dict(self.fit.values),
            "warnings": list(self.warnings),
        }
        if series:
            out["torque"] = {"t_s": self.t_s.tolist(),
                             "implied_friction_torque_nm": (-self.fit.implied_friction_nm).tolist(),
                             "modelled_friction_torque_nm": (-self.fit.modelled_friction_nm).tolist()}
        return out


#: Points of the modelled-vs-implied torque a stored identification keeps (evenly spaced in time).
MAX_TORQUE_POINTS = 2000


def identification_record(identification: Identification, against: DeviceProfile,
                          max_points: int = MAX_TORQUE_POINTS) -> dict[str, Any]:
    """The `regenlab identify --json` record (the fit of (5.4) against (5.1)) plus what a stored
    identification needs: `device`, the whole identified profile (what adopting it stores), `profile`, the one it was identified
    `against` (given to `identify`, or the log's), and `torque`, the implied and modelled
    friction torque at the knee of at most `max_points` used samples, evenly spaced (`max_points`
    of the n samples, every one when n ≤ `max_points`)."""
    out = identification.to_dict(series=True)
    torque = out.pop("torque")
    n = len(torque["t_s"])
    keep = np.unique(np.linspace(0, n - 1, max_points).round().astype(np.int64)) if n > max_points else np.arange(n)
    out["torque"] = {name: [column[k] for k in keep] for name, column in torque.items()} | {"n_samples": n}
    out["device"] = identification.device.model_dump(mode="json")
    out["profile"] = against.model_dump(mode="json")
    if not math.isfinite(out["r2"]):  # no spread in the implied torque: R² is undefined (JSON has no NaN)
        out["r2"] = None
    return out


def balance_terms(swing: SwingSamples, drive: DriveParams, gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
                  current_magnitude_a: FloatArray | None = None) -> BalanceTerms:
    """The columns of (5.4) equated with (5.1): n·k·i + I·θ̈_S + m·l·P = F, F the friction of (5.1)
    carried to the knee by r (section 5.2.1), sgn exact; |i| of the β term is `current_magnitude_a`
    (default |i|; a noisy log gives `unbiased_current_magnitude`)."""
    knee = swing.knee_angle_rad
    velocity = swing.knee_velocity_rad_s
    current = swing.motor_current_a
    magnitude = np.abs(current) if current_magnitude_a is None else current_magnitude_a
    r = drive_model.friction_reflection(knee, drive)
    sign = np.sign(velocity)
    theta = swing.shank_angle_rad
    pivot = swing.knee_accel_x_m_s2 * np.cos(theta) + (swing.knee_accel_y_m_s2 + gravity_m_s2) * np.sin(theta)
    friction = np.column_stack([r * r * velocity, r * sign, r * magnitude * sign])
    return BalanceTerms(drive_model.motor_torque_at_knee(knee, current, drive), np.asarray(swing.shank_accel_rad_s2,
                        dtype=np.float64), pivot, friction)


def fit_balance(terms: BalanceTerms, clusters: IntArray, leg: LegParams | None) -> FitResult:
    """Robust linear least squares of n·k·i + I·θ̈_S + m·l·P = F ((5.4) against (5.1)) for b, τ_C, β,
    and for I and m·l when `leg` is None; 95 % intervals from the stride-clustered sandwich."""
    if leg is None:
        target = terms.motor_nm
        design = np.column_stack([terms.friction, -terms.shank_accel_rad_s2, -terms.pivot_m_s2])
        names = FRICTION_FIELDS + LEG_FIELDS
    else:
        target = terms.motor_nm + leg.inertia_about_knee_kg_m2 * terms.shank_accel_rad_s2 + (
            leg.shank_foot_mass_kg * leg.com_distance_m * terms.pivot_m_s2)
        design = terms.friction
        names = FRICTION_FIELDS
    _check_determined(design, target, names)
    groups = np.unique(clusters).size
    if groups < 2:
        raise ParameterError("strides", f"the fit needs swing samples of at least 2 strides, got {groups}")
    estimate, residual, scale = _robust_lstsq(design, target)
    covariance = _clustered_covariance(design, residual, scale, clusters)
    half = student_t.ppf(0.975, groups - 1) * np.sqrt(np.diag(covariance))
    friction = terms.friction @ estimate[:3]
    implied = target - design[:, 3:] @ estimate[3:]
    spread = float(np.sum((implied - implied.mean()) ** 2))
    return FitResult(
        values={name: float(value) for name, value in zip(names, estimate)},
        ci95={name: (float(value - h), float(value + h)) for name, value, h in zip(names, estimate, half)},
        r2=1.0 - float(np.sum(residual**2)) / spread if spread > 0 else float("nan"),
        rms_residual_nm=float(np.sqrt(np.mean(residual**2))),
        implied_friction_nm=implied, modelled_friction_nm=friction, clusters=groups,
    )


#: A unique balance leaves one small singular value in the normalised [design | target] (the
#: relation itself); a second one below this (relative to the largest) means a second relation
#: fits as well: the data do not determine the parameters.
MIN_SECOND_SINGULAR_VALUE = 0.02


def _check_determined(design: FloatArray, target: FloatArray, names: tuple[str, ...]) -> None:
    if design.shape[0] <= design.shape[1]:
        raise ParameterError(", ".join(names), f"{design.shape[0]} usable swing samples cannot determine "
                             f"{design.shape[1]} parameters")
    augmented = np.column_stack([design, target])
    augmented = augmented / np.maximum(np.linalg.norm(augmented, axis=0), np.finfo(float).tiny)
    singular = np.linalg.svd(augmented, compute_uv=False)
    second = float(singular[-2] / singular[0])
    if not second >= MIN_SECOND_SINGULAR_VALUE:
        hint = (" With the leg unknown and the motor only braking (i opposite to θ̇_K), n·k·i is proportional to "
                "the β regressor r·|i|·sgn θ̇_K (exactly so in the lead-screw frame): the balance is then homogeneous "
                "and only ratios of I, m·l, b, τ_C and β are identifiable; keep the leg known (no --leg) or log "
                "swings with motoring current." if len(names) > len(FRICTION_FIELDS) else
                " Is the motor current zero throughout, or the knee velocity of one sign?")
        raise ParameterError(", ".join(names), f"the swing samples do not determine them: a second relation fits "
                             f"as well (second-smallest singular value {second:.3g} of the normalised balance, "
                             f"limit {MIN_SECOND_SINGULAR_VALUE:g}).{hint}")


def _robust_lstsq(design: FloatArray, target: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Soft-L1 robust least squares started from ordinary least squares, the loss scale the
    normalised MAD of the ordinary residuals; (estimate, residual, scale)."""
    column_scale = np.maximum(np.abs(design).max(axis=0), np.finfo(float).tiny)
    scaled = design / column_scale
    start, *_ = np.linalg.lstsq(scaled, target, rcond=None)
    ordinary = target - scaled @ start
    scale = 1.4826 * float(np.median(np.abs(ordinary - np.median(ordinary))))
    if not scale > 1e-12 * max(float(np.abs(target).max()), 1.0):  # an exact fit: nothing to be robust against
        return start / column_scale, ordinary, 0.0
    fit = least_squares(lambda p: scaled @ p - target, start, jac=lambda p: scaled, loss="soft_l1", f_scale=scale,
                        method="trf", x_scale="jac")
    estimate = fit.x / column_scale
    return estimate, target - design @ estimate, scale


def _clustered_covariance(design: FloatArray, residual: FloatArray, scale: float, clusters: IntArray) -> FloatArray:
    """Sandwich covariance of the soft-L1 M-estimate, scores summed per stride:
    B⁻¹·(Σ_s g_s·g_sᵀ)·B⁻¹·G/(G − 1), ψ(r) = r/√(1 + (r/c)²), B = Σ ψ'(r)·x·xᵀ."""
    if scale == 0.0:
        psi, slope = residual, np.ones_like(residual)
    else:
        u2 = (residual / scale) ** 2
        psi, slope = residual / np.sqrt(1.0 + u2), (1.0 + u2) ** -1.5
    bread = np.linalg.inv(design.T @ (design * slope[:, None]))
    labels, index = np.unique(clusters, return_inverse=True)
    scores = np.zeros((labels.size, design.shape[1]))
    np.add.at(scores, index, design * psi[:, None])
    return bread @ (scores.T @ scores) @ bread * labels.size / (labels.size - 1)


#: Samples either side whose mean gives the sign of the current in `unbiased_current_magnitude`.
SIGN_NEIGHBOURS = 3


def unbiased_current_magnitude(motor_current_a: FloatArray) -> FloatArray:
    """|i| of (5.1)'s β term from a noisy current, as s·i with s the sign of the mean of the
    `SIGN_NEIGHBOURS` samples either side (the sample itself left out).

    |i + e| is biased upwards by about 0.8·σ_e wherever the true current is near zero (the
    unbraked start of swing extension), and that bias loads on β and τ_C alike.  s is independent
    of the sample's own noise e, so E[s·(i + e)] = E[s]·i: |i| where |i| is well above the noise,
    about 0 where i is 0; the noise enters linearly and the later smoothing averages it out."""
    current = np.asarray(motor_current_a, dtype=np.float64)
    kernel = np.ones(2 * SIGN_NEIGHBOURS + 1)
    kernel[SIGN_NEIGHBOURS] = 0.0
    # the ends reuse samples (mode "nearest"), but no used sample's window reaches them
    neighbours = convolve1d(current, kernel / kernel.sum(), mode="nearest")
    return np.sign(neighbours) * current


@lru_cache(maxsize=64)
def _reference_pivot(walking_speed_m_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    ref = reference_stride(walking_speed_m_s)
    return ref.t_s, ref.knee_accel_x_m_s2, ref.knee_accel_y_m_s2


def _odd_window(seconds: float, rate_hz: float, polyorder: int) -> int:
    window = max(int(round(seconds * rate_hz)), polyorder + 2)
    return window | 1


@dataclass(frozen=True)
class _Strides:
    """The swing samples of the usable strides (whole strides, heel strike to heel strike)."""

    samples: TrialSamples
    start: IntArray
    end: IntArray
    speed_m_s: FloatArray
    used: npt.NDArray[np.bool_]  # per sample of the trial: in a usable sample window
    rejected: tuple[StrideRejection, ...]
    samples_rejected: dict[str, int]


def _check_channels(samples: TrialSamples) -> None:
    for name in NEEDED_CHANNELS:
        column = samples.get(name)
        if column is None:
            raise LogFormatError("missing_field", f"identification needs the channel {name}, which the log lacks",
                                 field=name)
        if np.shape(column) != (len(samples),):
            raise LogFormatError("length_mismatch", f"field {name} has {np.shape(column)} samples, t_s has "
                                 f"{len(samples)}", field=name)


def _swing_strides(samples: TrialSamples, options: IdentifyOptions, window: int) -> _Strides:
    """Usable strides and the mask of samples whose filter window lies wholly in their swing."""
    seg = segment_strides(samples, options.gait)
    if len(seg) == 0:
        reasons = "; ".join(seg.warnings) or "no complete stride"
        raise LogFormatError("no_swing", f"the log has no swing phase to identify from ({reasons})",
                             channel="axial_force_n")
    speeds = np.asarray(walking_speeds(samples, seg))
    logged = samples.get("walking_speed_m_s")
    n = len(samples)
    knee, velocity = samples["knee_angle_rad"], samples["knee_velocity_rad_s"]
    guard = int(round(options.toe_off_guard_s * samples.sample_rate_hz))
    in_swing = np.zeros(n, dtype=bool)
    rejected: list[StrideRejection] = []
    keep: list[int] = []
    for j in range(len(seg)):
        start, toe_off, end = int(seg.start_idx[j]), int(seg.toe_off_idx[j]), int(seg.end_idx[j])
        if logged is not None:  # the device's own estimate, constant over a stride: its median is exact
            speeds[j] = float(np.median(logged[start:end + 1]))
        reason = _stride_problem(seg.flags[j], float(speeds[j]))
        if reason:
            rejected.append(StrideRejection(j, float(samples.t_s[start]), reason))
            continue
        in_swing[toe_off + guard:end] = True  # the heel strike sample already carries load
        keep.append(j)
    near_stop = in_swing & (knee < options.extension_margin_rad)
    slow = in_swing & ~near_stop & (np.abs(velocity) < options.min_knee_speed_rad_s)
    valid = in_swing & ~near_stop & ~slow
    used = binary_erosion(valid, np.ones(window + 4, dtype=bool), border_value=0)  # +4: the five-point derivative
    counts = {"near_extension_stop": int(near_stop.sum()), "knee_speed_below_threshold": int(slow.sum()),
              "filter_window_leaves_swing": int((valid & ~used).sum())}
    final: list[int] = []
    for j in keep:
        start, end = int(seg.start_idx[j]), int(seg.end_idx[j])
        count = int(used[start:end].sum())
        if count < options.min_samples_per_stride:
            rejected.append(StrideRejection(j, float(samples.t_s[start]),
                                            f"{count} usable swing samples (fewer than {options.min_samples_per_stride})"))
            used[start:end] = False
        else:
            final.append(j)
    chosen = np.asarray(final, dtype=np.int64)
    return _Strides(samples, seg.start_idx[chosen], seg.end_idx[chosen], speeds[chosen], used,
                    tuple(sorted(rejected, key=lambda r: r.index)), counts)


def _stride_problem(flags: tuple[str, ...], speed_m_s: float) -> str:
    if flags:
        return "flagged by the gait analysis: " + ", ".join(flags)
    if not MIN_SPEED_M_S <= speed_m_s <= MAX_SPEED_M_S:
        return (f"walking speed {speed_m_s:.2f} m/s outside the reference gait's {MIN_SPEED_M_S}–{MAX_SPEED_M_S} m/s "
                "(the knee joint's acceleration comes from it)")
    return ""


def _stride_terms(strides: _Strides, drive: DriveParams, lead_s: float, window: int, polyorder: int
                  ) -> tuple[BalanceTerms, IntArray, FloatArray]:
    """The smoothed balance columns of the used samples, their stride numbers and times, with the
    reference gait's knee acceleration timed from heel strike − `lead_s`."""
    s = strides.samples
    dt = 1.0 / s.sample_rate_hz
    parts: list[BalanceTerms] = []
    labels: list[IntArray] = []
    times: list[FloatArray] = []
    for j, (start, end) in enumerate(zip(strides.start, strides.end)):
        window_slice = slice(int(start), int(end) + 1)
        t_local = s.t_s[window_slice] - s.t_s[start] + lead_s
        ref_t, ref_x, ref_y = _reference_pivot(float(strides.speed_m_s[j]))
        velocity = s["shank_velocity_rad_s"][window_slice]
        swing = SwingSamples(
            stride=np.full(t_local.shape, j), knee_angle_rad=s["knee_angle_rad"][window_slice],
            knee_velocity_rad_s=s["knee_velocity_rad_s"][window_slice],
            motor_current_a=s["motor_current_a"][window_slice],
            shank_angle_rad=s["shank_angle_rad"][window_slice],
            shank_accel_rad_s2=savgol_filter(velocity, 5, 4, deriv=1, delta=dt),
            knee_accel_x_m_s2=np.interp(t_local, ref_t, ref_x), knee_accel_y_m_s2=np.interp(t_local, ref_t, ref_y))
        terms = balance_terms(swing, drive, current_magnitude_a=unbiased_current_magnitude(swing.motor_current_a))
        # the linear filter applied to every column of the balance (and so to both sides)
        smooth = BalanceTerms(*(savgol_filter(column, window, polyorder, axis=0) for column in (
            terms.motor_nm, terms.shank_accel_rad_s2, terms.pivot_m_s2, terms.friction)))
        mask = strides.used[window_slice]
        parts.append(smooth.select(mask))
        labels.append(np.full(int(mask.sum()), j))
        times.append(s.t_s[window_slice][mask])
    joined = BalanceTerms(*(np.concatenate([getattr(p, name) for p in parts]) for name in (
        "motor_nm", "shank_accel_rad_s2", "pivot_m_s2", "friction")))
    return joined, np.concatenate(labels), np.concatenate(times)


def identify(samples: TrialSamples, device: DeviceProfile | None = None,
             options: IdentifyOptions = IdentifyOptions()) -> Identification:
    """Identify b, τ_C and β of (5.1) (in `device`'s friction frame, section 5.2.1) and, with
    `options.identify_leg`, I and m·l of (5.4), from the swing phases of a trial."""
    device = device or samples.device
    _check_channels(samples)
    rate = samples.sample_rate_hz
    window = _odd_window(options.smoothing_window_s, rate, options.smoothing_polyorder)
    strides = _swing_strides(samples, options, window)
    if strides.start.size == 0:
        raise LogFormatError("no_swing", "no stride has a usable swing phase: " + "; ".join(
            f"stride {r.index} {r.reason}" for r in strides.rejected[:5]), channel="axial_force_n")
    leg = None if options.identify_leg else device.leg
    best: tuple[float, float, FitResult, FloatArray, int] | None = None
    for lead in np.linspace(0.0, options.max_heel_strike_lead_samples, 9) / rate:
        terms, clusters, times = _stride_terms(strides, device.drive, float(lead), window, options.smoothing_polyorder)
        fit = fit_balance(terms, clusters, leg)
        if best is None or fit.rms_residual_nm < best[0]:
            best = (fit.rms_residual_nm, float(lead), fit, times, int(terms.motor_nm.size))
    assert best is not None
    _, lead, fit, times, used = best
    warnings = tuple(f"{name} estimated {fit.values[name]:.3g} < 0: the profile holds 0" for name in FRICTION_FIELDS
                     if fit.values[name] < 0.0)
    return Identification(
        device=identified_device(device, fit.values), fit=fit, strides_used=fit.clusters,
        strides_rejected=strides.rejected, samples_used=used, samples_rejected=strides.samples_rejected,
        heel_strike_lead_s=lead, t_s=times, warnings=warnings)


def identified_device(device: DeviceProfile, values: dict[str, float]) -> DeviceProfile:
    """`device` with the identified friction of (5.1) and, if present, I and l = (m·l)/m of (5.4)
    (the mass stays the profile's: only m·l is identifiable).  A friction estimate below 0 (noise,
    when the friction is small against it) is held at 0, the bound of the profile; the fit's
    `values` and `ci95` keep the estimate."""
    try:
        drive = DriveParams(**(device.drive.model_dump() | {name: max(values[name], 0.0) for name in FRICTION_FIELDS}))
        leg = device.leg
        if "inertia_about_knee_kg_m2" in values:
            leg = LegParams(shank_foot_mass_kg=leg.shank_foot_mass_kg,
                            inertia_about_knee_kg_m2=values["inertia_about_knee_kg_m2"],
                            com_distance_m=values["mass_com_distance_kg_m"] / leg.shank_foot_mass_kg)
    except ValidationError as error:
        first = error.errors()[0]
        raise ParameterError(".".join(str(p) for p in first["loc"]) or "identified profile",
                             f"the identified value is not a valid parameter ({first['msg']}): the fit does not "
                             "describe this device") from None
    return device.model_copy(update={"drive": drive, "leg": leg})
