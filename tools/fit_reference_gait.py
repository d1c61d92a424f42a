"""Write worker/regenlab_core/data/reference_gait_fit.json from Winter's published gait data.

Usage:  python tools/fit_reference_gait.py [DATA_DIR]   (default: ../shared/data from the repo root)

Inputs (read only, never copied into RegenLab):
  * winter2009-appendixA-raw-markers/WinterTableA1.txt — Winter (2009) Appendix A Table A.1,
    raw sagittal markers [cm], 69.9 Hz, right heel contact at frames 28 and 97;
  * winter1983-cadence-averages/winter1983_level_walking_2pct.csv — Winter (1983) slow /
    natural / fast cadence hip and knee angles and net knee moment (extensor positive, per kg
    of body mass; the crank-slider paper's gait input) at 2 % of stride;
  * winter1991-natural-cadence-biomac/winter_normal_biomac.csv — natural-cadence vertical
    ground reaction force (for the natural-cadence toe-off).

Output: least-squares Fourier series (HARMONICS harmonics, period one stride) of the thigh
and knee angles and of the hip / knee marker positions of Appendix A, and of the cadence
curves.  A K-harmonic periodic fit is the low-pass filter here (K = 8 at a 1.01 Hz stride
rate keeps content below ~8 Hz, close to Winter's 6 Hz Butterworth); derivatives are taken
analytically from it.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "worker"))

from regenlab_core.reference_gait import FourierSeries  # noqa: E402

FloatArray = npt.NDArray[np.float64]

HARMONICS = 8
FRAME_RATE_HZ = 69.9
HEEL_STRIKE_FRAMES = (28, 97)
TOE_OFF_FRAME = 70
APPENDIX_SPEED_M_S = 1.43  # stride length 1.41 m from heel X at heel contacts / 0.987 s
NATURAL_SPEED_M_S = 1.325  # Winter natural cadence (BioMAC-Sim-Toolbox copy, scalar `speed`)
TOE_OFF_GRF_BW = 0.03  # vertical GRF threshold for toe-off (≈ 20 N at 70 kg, the F0 of Table 5.3)
OUTPUT = REPO / "worker" / "regenlab_core" / "data" / "reference_gait_fit.json"

PROVENANCE = (
    "Parametric reference gait made by RegenLab's tools/fit_reference_gait.py. Derived from "
    "D. A. Winter, Biomechanics and Motor Control of Human Movement, 4th ed., Wiley 2009, Appendix A, "
    "Table A.1 raw markers (one stride, heel contact frames 28-97, 69.9 Hz; copy in BMClab/BMC "
    "data/WinterTableA1.txt, CC BY 4.0), and from D. A. Winter, Biomechanical Motor Patterns in Normal "
    "Walking, J. Motor Behavior 15(4):302-330, 1983, slow/natural/fast cadence hip and knee angle and net knee moment (per kg) averages "
    "and net knee moment per kg (stride times 1.417/1.143/0.987 s; copy in UM-LoCoLab/Convex_Optimization_for_PEAs), natural-cadence "
    "vertical GRF and speed 1.325 m/s from the BioMAC-Sim-Toolbox copy (Winter 1991). Only Fourier "
    "coefficients of RegenLab's own fits are stored; no source table is reproduced."
)


def fit_periodic(phase: FloatArray, values: FloatArray, harmonics: int, trend: bool = False) -> tuple[FourierSeries, float]:
    """Least-squares a0 + [c·u] + Σ a_k cos 2πku + b_k sin 2πku; returns (series, c)."""
    k = np.arange(1, harmonics + 1)
    arg = 2.0 * np.pi * np.outer(phase, k)
    columns = [np.ones_like(phase)] + ([phase] if trend else []) + [np.cos(arg), np.sin(arg)]
    design = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(design, values, rcond=None)
    offset = 2 if trend else 1
    series = FourierSeries(float(coef[0]), coef[offset : offset + harmonics], coef[offset + harmonics :])
    return series, float(coef[1]) if trend else 0.0


def read_markers(path: Path) -> dict[str, FloatArray]:
    """Table A.1 columns in metres, keyed e.g. 'hip_x'; plus 'frame'."""
    rows = np.loadtxt(path, skiprows=2)
    names = ["rib", "hip", "knee", "fibula", "ankle", "heel", "mt5", "toe"]
    out = {"frame": rows[:, 0]}
    for j, name in enumerate(names):
        out[f"{name}_x"] = rows[:, 2 + 2 * j] / 100.0
        out[f"{name}_y"] = rows[:, 3 + 2 * j] / 100.0
    return out


def segment_angle(prox_x: FloatArray, prox_y: FloatArray, dist_x: FloatArray, dist_y: FloatArray) -> FloatArray:
    """Angle of the proximal->distal line from the downward vertical, distal end forward positive."""
    return np.arctan2(dist_x - prox_x, prox_y - dist_y)


def appendix_series(markers: dict[str, FloatArray]) -> tuple[dict[str, Any], float]:
    stride_frames = HEEL_STRIKE_FRAMES[1] - HEEL_STRIKE_FRAMES[0]
    phase = (markers["frame"] - HEEL_STRIKE_FRAMES[0]) / stride_frames
    thigh = segment_angle(markers["hip_x"], markers["hip_y"], markers["knee_x"], markers["knee_y"])
    shank = segment_angle(markers["fibula_x"], markers["fibula_y"], markers["ankle_x"], markers["ankle_y"])
    series: dict[str, Any] = {}
    series["thigh_angle_rad"] = fit_periodic(phase, thigh, HARMONICS)[0].to_json()
    series["knee_angle_rad"] = fit_periodic(phase, thigh - shank, HARMONICS)[0].to_json()
    hip_x, hip_rate = fit_periodic(phase, markers["hip_x"], HARMONICS, trend=True)
    knee_x, _ = fit_periodic(phase, markers["knee_x"], HARMONICS, trend=True)
    series["hip_x_m"] = hip_x.to_json()
    series["knee_x_m"] = knee_x.to_json()
    series["hip_y_m"] = fit_periodic(phase, markers["hip_y"], HARMONICS)[0].to_json()
    series["knee_y_m"] = fit_periodic(phase, markers["knee_y"], HARMONICS)[0].to_json()
    stride_s = stride_frames / FRAME_RATE_HZ
    return series, hip_rate / stride_s


def cadence_series(path: Path) -> dict[str, Any]:
    table: dict[str, dict[str, list[float]]] = {}
    with path.open(newline="") as handle:
        for row in csv.DictReader(handle):
            entry = table.setdefault(row["cadence"], {"pct": [], "hip": [], "knee": [], "moment": [], "T": []})
            entry["pct"].append(float(row["gait_pct"]))
            entry["hip"].append(float(row["hip_angle_deg"]))
            entry["knee"].append(float(row["knee_angle_deg"]))
            entry["moment"].append(float(row["knee_moment_Nm_per_kg"]))
            entry["T"].append(float(row["stride_time_s"]))
    out: dict[str, Any] = {}
    for cadence, entry in table.items():
        pct = np.asarray(entry["pct"])
        keep = pct < 100.0  # 100 % repeats 0 % of a periodic curve
        phase = pct[keep] / 100.0
        out[cadence] = {
            "stride_duration_s": entry["T"][0],
            "hip_angle_rad": fit_periodic(phase, np.radians(entry["hip"])[keep], HARMONICS)[0].to_json(),
            "knee_angle_rad": fit_periodic(phase, np.radians(entry["knee"])[keep], HARMONICS)[0].to_json(),
            "knee_moment_nm_per_kg": fit_periodic(phase, np.asarray(entry["moment"])[keep], HARMONICS)[0].to_json(),
        }
    return out


def natural_toe_off_fraction(path: Path) -> float:
    """First crossing (linear interpolation) of vertical GRF below TOE_OFF_GRF_BW after mid-stance."""
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    pct = np.array([float(r["gait_pct_from_R_HS"]) for r in rows])
    grf = np.array([float(r["GRF_y_r_mean_BW"]) for r in rows])
    j = int(np.flatnonzero((pct >= 30) & (grf < TOE_OFF_GRF_BW))[0])
    frac = (grf[j - 1] - TOE_OFF_GRF_BW) / (grf[j - 1] - grf[j])
    return float((pct[j - 1] + frac * (pct[j] - pct[j - 1])) / 100.0)


def build_fit(data_dir: Path) -> dict[str, Any]:
    """The fit document (pure function of the data folder)."""
    markers = read_markers(data_dir / "winter2009-appendixA-raw-markers" / "WinterTableA1.txt")
    series, progression_m_s = appendix_series(markers)
    stride_frames = HEEL_STRIKE_FRAMES[1] - HEEL_STRIKE_FRAMES[0]
    return {
        "format": "regenlab.reference_gait_fit",
        "version": 1,
        "provenance": PROVENANCE,
        "harmonics": HARMONICS,
        "phase": "u = time since heel strike / stride duration; angles in rad (DESIGN conventions), positions in m",
        "natural_walking_speed_m_s": NATURAL_SPEED_M_S,
        "appendix_a": {
            "stride_duration_s": stride_frames / FRAME_RATE_HZ,
            "walking_speed_m_s": APPENDIX_SPEED_M_S,
            "hip_progression_m_s": progression_m_s,
            "series": series,
        },
        "cadence": cadence_series(data_dir / "winter1983-cadence-averages" / "winter1983_level_walking_2pct.csv"),
        "toe_off_fraction": {
            "appendix_a": (TOE_OFF_FRAME - HEEL_STRIKE_FRAMES[0]) / stride_frames,
            "natural": natural_toe_off_fraction(
                data_dir / "winter1991-natural-cadence-biomac" / "winter_normal_biomac.csv"
            ),
        },
    }


def main(argv: list[str]) -> int:
    data_dir = Path(argv[1]) if len(argv) > 1 else REPO.parent / "shared" / "data"
    document = build_fit(data_dir)
    OUTPUT.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {OUTPUT.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
