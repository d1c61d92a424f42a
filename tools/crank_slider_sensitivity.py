"""Print the sensitivity table of the crank-slider paper's figures to the input handling (README).

Usage:  python tools/crank_slider_sensitivity.py [DATA_DIR]   (default: ../shared/data from the repo root)

Each row changes one thing from RegenLab's default (body mass 75 kg; Winter's fast cadence from the
shipped 8-harmonic Fourier fit with analytic derivatives; gait grid 0.5 ms, RK4 step 1 ms) and shows
the paper's figures: Table IV under the basic model (Δq_C, ΔE_C), under the Coulomb model with the
selected ballscrew (F_P 142.1 N: ΔE_C, human input, peak (W20) force of the basic model), and Table V
under the efficiency model (ΔE_C, (W19) tracking).  The alternative inputs are made here from the
2 % table of ../shared/data (read only): a 24-harmonic series through all 50 samples (trigonometric
interpolation) and periodic cubic splines with their own derivatives.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "worker"), str(REPO / "schema")]

from regenlab_core.crank_slider import models  # noqa: E402
from regenlab_core.crank_slider.design import evaluate_design, peak_axial_force_n  # noqa: E402
from regenlab_core.crank_slider.gait_input import KneeGait, winter_knee_gait  # noqa: E402
from regenlab_core.crank_slider.models import DesignBatch  # noqa: E402
from regenlab_core.reference_gait import FourierSeries  # noqa: E402
from regenlab_schema import TABLE_IV_DESIGN, TABLE_V_DESIGN, BallscrewFriction, CrankSliderFixed  # noqa: E402

PAPER = {"dq": 0.3932, "de": 11.94, "coulomb_e": 7.95, "human": 26.58, "peak": 1421.0, "eff_e": 1.85, "rms": 0.0011}
SELECTED = BallscrewFriction(preload_n=142.1)


def _table(data_dir: Path) -> tuple[float, np.ndarray, np.ndarray]:
    with (data_dir / "winter1983-cadence-averages" / "winter1983_level_walking_2pct.csv").open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["cadence"] == "fast"]
    period = float(rows[0]["stride_time_s"])
    angle = np.radians([float(r["knee_angle_deg"]) for r in rows])[:-1]  # 100 % repeats 0 %
    moment = np.array([float(r["knee_moment_Nm_per_kg"]) for r in rows])[:-1]
    return period, angle, moment


def _gait(base: KneeGait, angle, velocity, accel, moment_per_kg, mass: float) -> KneeGait:
    return replace(base, knee_angle_rad=angle, knee_velocity_rad_s=velocity, knee_accel_rad_s2=accel,
                   knee_moment_nm=mass * moment_per_kg, body_mass_kg=mass)


def fourier_input(data_dir: Path, mass: float, harmonics: int) -> KneeGait:
    """Winter's fast cadence through a `harmonics`-harmonic series (24: through every sample)."""
    period, angle, moment = _table(data_dir)
    base = winter_knee_gait("fast", mass)
    u = base.t_s / period
    knee, load = FourierSeries.fit_samples(angle, harmonics), FourierSeries.fit_samples(moment, harmonics)
    return _gait(base, knee.evaluate(u), knee.evaluate(u, 1) / period, knee.evaluate(u, 2) / period**2,
                 load.evaluate(u), mass)


def spline_input(data_dir: Path, mass: float) -> KneeGait:
    """Periodic cubic splines through the 2 % samples, derivatives of the angle's spline."""
    period, angle, moment = _table(data_dir)
    base = winter_knee_gait("fast", mass)
    knots = np.linspace(0.0, period, angle.size + 1)
    knee = CubicSpline(knots, np.append(angle, angle[0]), bc_type="periodic")
    load = CubicSpline(knots, np.append(moment, moment[0]), bc_type="periodic")
    t = base.t_s
    return _gait(base, knee(t), knee(t, 1), knee(t, 2), load(t), mass)


def figures(gait: KneeGait) -> dict[str, float]:
    basic = evaluate_design("basic", TABLE_IV_DESIGN, gait)
    coulomb = evaluate_design("coulomb", TABLE_IV_DESIGN, gait, ballscrew=SELECTED)
    efficiency = evaluate_design("efficiency", TABLE_V_DESIGN, gait)
    peak = float(peak_axial_force_n(DesignBatch.of([TABLE_IV_DESIGN]), gait, CrankSliderFixed())[0])
    return {"dq": basic.delta_charge_c, "de": basic.delta_energy_j, "coulomb_e": coulomb.delta_energy_j,
            "human": coulomb.human_energy_j, "peak": peak, "eff_e": efficiency.delta_energy_j,
            "rms": efficiency.rms_tracking_rad}


def _per_rev_lead_friction(gait: KneeGait) -> dict[str, float]:
    """The Coulomb row with (W8) read with the lead per revolution (l·2π) instead of the l of (W4)."""
    original = models.coulomb_friction_torques_nm
    models.coulomb_friction_torques_nm = lambda lead, screw, preload: original(np.asarray(lead) * 2 * np.pi, screw, preload)
    try:
        from regenlab_core.crank_slider import inversion, simulation

        inversion.coulomb_friction_torques_nm = simulation.coulomb_friction_torques_nm = models.coulomb_friction_torques_nm
        result = evaluate_design("coulomb", TABLE_IV_DESIGN, gait, ballscrew=SELECTED)
    finally:
        inversion.coulomb_friction_torques_nm = simulation.coulomb_friction_torques_nm = original
        models.coulomb_friction_torques_nm = original
    return {"coulomb_e": result.delta_energy_j, "human": result.human_energy_j}


def main(argv: list[str]) -> int:
    data_dir = Path(argv[1]) if len(argv) > 1 else REPO.parent / "shared" / "data"
    rows: list[tuple[str, dict[str, float]]] = [("paper", PAPER), ("RegenLab default (75 kg)", figures(winter_knee_gait("fast")))]
    for mass in (70.0, 80.0, 83.0):
        rows.append((f"body mass {mass:g} kg", figures(winter_knee_gait("fast", mass))))
    rows.append(("24 harmonics (through every sample)", figures(fourier_input(data_dir, 75.0, 24))))
    rows.append(("periodic cubic splines", figures(spline_input(data_dir, 75.0))))
    rows.append(("grid 0.25 ms (RK4 0.5 ms)", figures(winter_knee_gait("fast", step_s=2.5e-4))))
    rows.append(("grid 2 ms (RK4 4 ms)", figures(winter_knee_gait("fast", step_s=2e-3))))
    rows.append(("(W8) with the lead per revolution", _per_rev_lead_friction(winter_knee_gait("fast"))))
    print("| input | Δq_C basic [C] | ΔE_C basic [J] | ΔE_C Coulomb [J] | human [J] | peak F (W20) [N] "
          "| ΔE_C efficiency [J] | RMS (W19) efficiency [rad] |")
    print("|---|---|---|---|---|---|---|---|")
    keys = ("dq", "de", "coulomb_e", "human", "peak", "eff_e", "rms")
    formats = (".4f", ".2f", ".2f", ".2f", ".0f", ".2f", ".2g")
    for label, values in rows:
        cells = [format(values[k], f) if k in values else "" for k, f in zip(keys, formats, strict=True)]
        print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
