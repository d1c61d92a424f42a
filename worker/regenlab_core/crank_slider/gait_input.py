"""The crank-slider paper's gait input: knee angle ϕ_k and moment M_k over one stride.

From RegenLab's Fourier fit of Winter's (1983) slow / natural / fast cadence averages
(`reference_gait`, written by tools/fit_reference_gait.py from the 2 % tables; the fit is the
interpolation, 8 harmonics per stride).  ϕ̇_k and ϕ̈_k are the fit's analytic derivatives.
Winter's moment is per kg of body mass, extensor positive; as the paper's input M_k of
(W5) it is M_k = body mass × Winter's moment (flexion positive ϕ_k, so M_k·ϕ̇_k > 0 where the
natural knee absorbs energy).  The paper does not state its body mass:
`DEFAULT_BODY_MASS_KG` is the mass at which the basic model with Table IV reproduces the
paper's 0.3932 C and 11.94 J per stride on the fast cadence (see README and
tools/crank_slider_sensitivity.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from ..errors import ParameterError
from ..reference_gait import load_fit

FloatArray = npt.NDArray[np.float64]

Cadence = Literal["slow", "natural", "fast"]
#: the CLI's cadence names and Winter's (the source calls natural cadence "normal")
CADENCE_SOURCE_NAMES: dict[str, str] = {"slow": "slow", "natural": "normal", "fast": "fast"}
#: body mass at which the basic model with Table IV gains 0.3932 C per stride on the fast cadence
#: (74.94 kg solves it exactly; 75.0 kg gives 0.3935 C and 11.95 J)
DEFAULT_BODY_MASS_KG = 75.0
#: sampling step of the gait input [s]; the simulation's RK4 step is twice it (its stages at the samples)
DEFAULT_STEP_S = 5e-4


@dataclass(frozen=True)
class KneeGait:
    """ϕ_k, ϕ̇_k, ϕ̈_k and M_k on a uniform grid t = 0 … T (both ends, an even number of steps), SI units."""

    cadence: str
    body_mass_kg: float
    stride_duration_s: float
    t_s: FloatArray
    knee_angle_rad: FloatArray
    knee_velocity_rad_s: FloatArray
    knee_accel_rad_s2: FloatArray
    knee_moment_nm: FloatArray

    @property
    def step_s(self) -> float:
        return float(self.t_s[1] - self.t_s[0])

    def human_energy_j(self) -> float:
        """∫ M_k ϕ̇_k dt over the stride, the energy the human puts into the actuator (SE of Fig 3) [J]."""
        return float(np.trapezoid(self.knee_moment_nm * self.knee_velocity_rad_s, self.t_s))


def winter_knee_gait(cadence: str = "fast", body_mass_kg: float = DEFAULT_BODY_MASS_KG,
                     step_s: float = DEFAULT_STEP_S) -> KneeGait:
    """One stride of Winter's cadence average as the input of (W5): ϕ_k(t) and M_k(t) = mass·M/kg."""
    if cadence not in CADENCE_SOURCE_NAMES:
        raise ParameterError("cadence", f"{cadence!r} is not one of {', '.join(CADENCE_SOURCE_NAMES)}")
    if not (10.0 <= body_mass_kg <= 400.0):
        raise ParameterError("body_mass_kg", f"{body_mass_kg!r} is outside the allowed range [10, 400] kg")
    if not (1e-5 <= step_s <= 0.02):
        raise ParameterError("step_s", f"{step_s!r} is outside the allowed range [1e-05, 0.02] s")
    average = load_fit().cadence(CADENCE_SOURCE_NAMES[cadence])
    period = average.stride_duration_s
    points = 2 * max(1, round(period / (2 * step_s))) + 1
    t = np.linspace(0.0, period, points)
    u = t / period
    knee = average.knee_angle_rad
    return KneeGait(
        cadence=cadence,
        body_mass_kg=float(body_mass_kg),
        stride_duration_s=period,
        t_s=t,
        knee_angle_rad=knee.evaluate(u),
        knee_velocity_rad_s=knee.evaluate(u, 1) / period,
        knee_accel_rad_s2=knee.evaluate(u, 2) / period**2,
        knee_moment_nm=body_mass_kg * average.knee_moment_nm_per_kg.evaluate(u),
    )

