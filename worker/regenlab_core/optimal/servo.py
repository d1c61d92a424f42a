"""Optimal regeneration in the generic servo system of the dissertation's Appendix I (Fig 5.14).

A mass-damper on a DC motor, uv_B = Ri + kq̇ (5.10) and τ = −ki + bq̇ + Iq̈ (5.11), regenerates
E = ∫ P_E dt over a fixed horizon (5.15), P_E = Ri² + kq̇i.  Pontryagin's principle, (5.16)–
(5.18), makes the optimally controlled system linear in (q, q̇, p1, p2):

    q̇ = v,   v̇ = −a·v − (B/I²)·p2 + τ/I,   ṗ1 = 0,   ṗ2 = B·v + a·p2 − p1,

with B = B_MPT = k²/(2R) and a = (B + b)/I, and the optimal damping B* = B(1 + p2/(I·q̇)) (5.19).
The boundary conditions are the initial state and, at T, p1 = σ1(q − q_DES), p2 = σ2(q̇ − q̇_DES)
(5.22; zero without goals).  `solve_servo` solves that two-point problem exactly: linear
multiple shooting on the exact exponential of short segments (a saddle, (5.20), cannot be
shot across a long horizon at once), and E is the integral of a quadratic form of the state,
computed exactly by Van Loan's block exponential.  `shoot_servo`
solves the same problem numerically, by shooting on p1(0), p2(0) with an adaptive integrator:
the method of Appendix II, checked here against the exact answer.  In the homogeneous case the
countdown closed form `homogeneous_damping` gives B*(T − t) without any integration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import root
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import spsolve

from regenlab_schema.optimal import ServoProblem

from ..errors import ParameterError, RegenLabError

FloatArray = npt.NDArray[np.float64]

MAX_SEGMENTS = 4000  #: most segments `solve_servo` takes: |λ|·T and a·T ≤ 2000 (where B* has sat at B_EFF for ~1e868 time constants)
MAX_STIFFNESS = 30.0  #: largest |λ|·T shot at once: beyond it e^{|λ|T} > 1e13 and a guess of p(0) loses its digits
_Q, _V, _P1, _P2, _ONE = range(5)


class ShootingError(RegenLabError):
    """Shooting did not meet its boundary conditions; `residual` is the sum of squared errors."""

    def __init__(self, residual: float, message: str) -> None:
        self.residual = residual
        super().__init__(message)


@dataclass(frozen=True)
class Behaviours:
    """The constant behaviours of section 5.7 [N·m·s/rad]."""

    b_e: float  #: k²/R: the short-circuited motor; regeneration for 0 < B < B_E
    b_mpt: float  #: B_E/2, maximum power transfer (5.12)
    b_eff: float  #: √(b² + B_E·b) − b, peak efficiency (5.13)


def behaviours(problem: ServoProblem) -> Behaviours:
    """B_E, B_MPT (5.12) and B_EFF (5.13) of the problem's motor and friction."""
    b_e = problem.torque_constant_nm_per_a**2 / problem.resistance_ohm
    b = problem.friction_nms_rad
    return Behaviours(b_e=b_e, b_mpt=b_e / 2.0, b_eff=math.sqrt(b * b + b_e * b) - b)


def eigenvalues(problem: ServoProblem) -> tuple[float, float]:
    """λ = ±(√b/I)·√(k_M² + b) of (5.20), k_M² = 2·B_MPT: the (q̇, p2) dynamics' saddle [1/s]."""
    b = problem.friction_nms_rad
    magnitude = math.sqrt(b) * math.sqrt(2.0 * behaviours(problem).b_mpt + b) / problem.inertia_kg_m2
    return -magnitude, magnitude


def _optimal_system(problem: ServoProblem) -> FloatArray:
    """The (q, q̇, p1/I, p2/I, 1) matrix of the optimally controlled system, (5.11) and (5.17) under (5.18).

    The co-states are carried divided by I: then every entry is of the order of a = (B + b)/I,
    whereas p2 itself meets q̇ through B/I² and B, a spread of 1/I² that made the exponential of
    a low-inertia problem overflow."""
    inertia, torque = problem.inertia_kg_m2, problem.torque_nm
    mpt = behaviours(problem).b_mpt
    a = (mpt + problem.friction_nms_rad) / inertia
    system = np.zeros((5, 5))
    system[_Q, _V] = 1.0
    system[_V, _V], system[_V, _P2], system[_V, _ONE] = -a, -mpt / inertia, torque / inertia
    system[_P2, _V], system[_P2, _P2], system[_P2, _P1] = mpt / inertia, a, -1.0
    return system


def _optimal_current_row(problem: ServoProblem) -> FloatArray:
    """g with i* = g·z, (5.18): i* = −(k/2R)(q̇ + p2/I)."""
    gain = problem.torque_constant_nm_per_a / (2.0 * problem.resistance_ohm)
    row = np.zeros(5)
    row[_V], row[_P2] = -gain, -gain
    return row


def _electrical_power_form(problem: ServoProblem, current_row: FloatArray, velocity: int) -> FloatArray:
    """Q with P_E = zᵀQz for a current i = g·z: P_E = R·i² + k·q̇·i."""
    unit = np.zeros(current_row.shape[0])
    unit[velocity] = 1.0
    cross = np.outer(unit, current_row)
    return problem.resistance_ohm * np.outer(current_row, current_row) + 0.5 * problem.torque_constant_nm_per_a * (
        cross + cross.T)


def _quadratic_integral(system: FloatArray, form: FloatArray, horizon_s: float) -> FloatArray:
    """∫₀ᵀ e^{Aᵀs} Q e^{As} ds, exactly, from one block exponential (Van Loan, 1978)."""
    n = system.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -system.T, form, system
    exponential = expm(block * horizon_s)
    return exponential[n:, n:].T @ exponential[:n, n:]


def _terminal_residual(problem: ServoProblem, end: FloatArray) -> FloatArray:
    """(5.22) divided by I: p1(T) − σ1(q(T) − q_DES) and p2(T) − σ2(q̇(T) − q̇_DES)."""
    inertia = problem.inertia_kg_m2
    return np.array([end[_P1] - problem.position_weight_j_per_rad2 / inertia * (end[_Q] - problem.position_goal_rad),
                     end[_P2] - problem.velocity_weight_j_s2_per_rad2 / inertia * (end[_V] - problem.velocity_goal_rad_s)])


def _initial_state(problem: ServoProblem, costates: FloatArray) -> FloatArray:
    return np.array([problem.position0_rad, problem.velocity0_rad_s, costates[0], costates[1], 1.0])


def _check_stiffness(problem: ServoProblem) -> None:
    stiffness = eigenvalues(problem)[1] * problem.horizon_s
    if stiffness > MAX_STIFFNESS:
        raise ParameterError("horizon_s", f"|λ|·T = {stiffness:.3g} exceeds {MAX_STIFFNESS:g}: over so long a horizon "
                             "the optimum sits at B_EFF to machine precision until its end, and the two-point problem "
                             f"cannot be solved to its digits; use T ≤ {MAX_STIFFNESS / eigenvalues(problem)[1]:.4g} s")


def _cost(problem: ServoProblem, energy_j: float, end: FloatArray) -> float:
    """J of (5.21): E plus the kinematic-goal terms Φ."""
    return float(energy_j + 0.5 * problem.position_weight_j_per_rad2 * (end[_Q] - problem.position_goal_rad) ** 2
                 + 0.5 * problem.velocity_weight_j_s2_per_rad2 * (end[_V] - problem.velocity_goal_rad_s) ** 2)


def _solution(problem: ServoProblem, t_s: FloatArray, states: FloatArray, energy_j: float) -> dict[str, object]:
    """The `ServoSolution` record of a trajectory of (q, q̇, p1, p2, 1) states (one row per instant)."""
    current = states @ _optimal_current_row(problem)
    velocity = states[:, _V]
    if not (np.all(np.isfinite(states)) and math.isfinite(energy_j)):
        raise ParameterError("velocity0_rad_s", "the optimal trajectory overflows double precision at these scales; "
                             "use a smaller initial velocity, goal or horizon")
    with np.errstate(all="ignore"):  # q̇ = 0 or a denormal q̇: B* is undefined there and shown as null
        damping = -problem.torque_constant_nm_per_a * current / velocity  # (5.19): B* = −k·i*/q̇
    known = (np.abs(velocity) > 1e-12 * max(abs(problem.velocity0_rad_s), 1e-300)) & np.isfinite(damping)
    shown = behaviours(problem)
    return {
        "t_s": t_s.tolist(),
        "damping_nms_rad": [float(value) if ok else None for value, ok in zip(damping, known)],
        "current_a": current.tolist(), "velocity_rad_s": velocity.tolist(), "position_rad": states[:, _Q].tolist(),
        "b_mpt": shown.b_mpt, "b_eff": shown.b_eff, "b_e": shown.b_e,
        "energy_j": energy_j, "cost_j": _cost(problem, energy_j, states[-1]),
        "eigenvalues": list(eigenvalues(problem)),
    }


def _segments(problem: ServoProblem) -> int:
    """Segments of the multiple shooting: each spans |λ|·h ≤ 1/2 and a·h ≤ 1/2, a = (B_MPT + b)/I,
    so no segment's exponential amplifies rounding by more than e^{1/2} (with b ≪ B_MPT the
    saddle is slow, |λ| ≪ a, but the system is far from normal and a sets the rounding); a
    ParameterError beyond MAX_SEGMENTS."""
    rate = max(eigenvalues(problem)[1], (behaviours(problem).b_mpt + problem.friction_nms_rad) / problem.inertia_kg_m2)
    spread = rate * problem.horizon_s
    if not 2.0 * spread <= MAX_SEGMENTS:
        raise ParameterError("horizon_s", f"the horizon spans {spread:.3g} time constants of the motor-damped "
                             f"shaft, more than the {MAX_SEGMENTS // 2} that can be solved to their digits; use "
                             f"T ≤ {MAX_SEGMENTS / 2 / rate:.4g} s")
    return max(1, math.ceil(2.0 * spread))


def _node_states(problem: ServoProblem, system: FloatArray, step_s: float, segments: int) -> FloatArray:
    """(q, q̇, p1, p2, 1) at the segment ends t_j = j·h, solved at once: z_{j+1} = e^{Ah}·z_j,
    the initial state and the terminal conditions (5.22), one well-conditioned linear system."""
    step = expm(system * step_s)
    n = 4 * (segments + 1)
    rows, cols, values, right = [], [], [], np.zeros(n)
    block_rows, block_cols = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    for j in range(segments):  # block bidiagonal: z_{j+1} − e^{Ah}·z_j = the input's share
        rows += [(4 * j + block_rows).ravel(), 4 * j + np.arange(4)]
        cols += [(4 * j + block_cols).ravel(), 4 * j + 4 + np.arange(4)]
        values += [-step[:4, :4].ravel(), np.ones(4)]
        right[4 * j:4 * j + 4] = step[:4, _ONE]
    last = 4 * segments
    position_weight = problem.position_weight_j_per_rad2 / problem.inertia_kg_m2  # (5.22) over I, as the co-states
    velocity_weight = problem.velocity_weight_j_s2_per_rad2 / problem.inertia_kg_m2
    boundary = [(last, _Q, 1.0), (last + 1, _V, 1.0), (last + 2, last + _P1, 1.0),
                (last + 2, last + _Q, -position_weight), (last + 3, last + _P2, 1.0),
                (last + 3, last + _V, -velocity_weight)]
    rows.append(np.array([row for row, _, _ in boundary]))
    cols.append(np.array([col for _, col, _ in boundary]))
    values.append(np.array([value for _, _, value in boundary]))
    right[last:last + 4] = [problem.position0_rad, problem.velocity0_rad_s,
                            -position_weight * problem.position_goal_rad, -velocity_weight * problem.velocity_goal_rad_s]
    matrix = csc_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    nodes = spsolve(matrix, right).reshape(segments + 1, 4)
    return np.column_stack([nodes, np.ones(segments + 1)])


def solve_servo(problem: ServoProblem) -> dict[str, object]:
    """The optimal trajectory of (5.15)–(5.22), exactly: `ServoSolution` fields.

    The optimally controlled system is linear, so its two-point problem is solved by linear
    multiple shooting on exact segment exponentials (`_node_states`), and E = ∫ zᵀQz dt is the sum
    of each segment's exact quadratic integral (`_quadratic_integral`)."""
    system = _optimal_system(problem)
    segments = _segments(problem)
    step_s = problem.horizon_s / segments
    nodes = _node_states(problem, system, step_s, segments)
    t_s = np.linspace(0.0, problem.horizon_s, problem.points)
    segment = np.minimum((t_s / step_s).astype(np.int64), segments - 1)
    states = np.array([expm(system * (t - j * step_s)) @ nodes[j] for t, j in zip(t_s, segment)])
    per_segment = _quadratic_integral(system, _electrical_power_form(problem, _optimal_current_row(problem), _V), step_s)
    energy_j = float(np.einsum("ji,ik,jk->", nodes[:-1], per_segment, nodes[:-1]))
    return _solution(problem, t_s, states, energy_j)


def shoot_servo(problem: ServoProblem, tolerance: float = 1e-12) -> dict[str, object]:
    """The same optimum found numerically: shooting on p1(0), p2(0), each guess integrated with
    an 8th-order Runge–Kutta (DOP853) to the boundary conditions (5.22).  Raises ShootingError
    with the sum of squared boundary errors when they are not met to `tolerance`."""
    _check_stiffness(problem)
    system, form = _optimal_system(problem), _electrical_power_form(problem, _optimal_current_row(problem), _V)

    def rates(_t: float, y: FloatArray) -> FloatArray:
        z = y[:5]
        return np.append(system @ z, z @ form @ z)

    def integrate(costates: FloatArray, t_eval: FloatArray | None = None):  # noqa: ANN202
        return solve_ivp(rates, (0.0, problem.horizon_s), np.append(_initial_state(problem, costates), 0.0),
                         method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_eval)

    scale = max(abs(problem.velocity0_rad_s), 1.0)  # of p/I, the co-states as carried
    found = root(lambda c: _terminal_residual(problem, integrate(c * scale).y[:5, -1]) / scale, np.zeros(2),
                 method="hybr", options={"xtol": 1e-14})
    costates = found.x * scale
    t_s = np.linspace(0.0, problem.horizon_s, problem.points)
    path = integrate(costates, t_eval=t_s)
    residual = float(np.sum(_terminal_residual(problem, path.y[:5, -1]) ** 2))
    if not residual <= tolerance * scale**2:  # hybr may stop short of xtol below rounding: the residual decides
        raise ShootingError(residual, f"shooting did not meet the boundary conditions (5.22): sum of squared errors "
                            f"{residual:.3g} after {found.nfev} integrations ({found.message})")
    return _solution(problem, t_s, path.y[:5].T, float(path.y[5, -1]))


def homogeneous_damping(problem: ServoProblem, countdown_s: npt.ArrayLike) -> FloatArray:
    """B* at T − t = countdown for τ = 0 and no position goal, in closed form [N·m·s/rad].

    With p2 = s·q̇ the co-state dynamics turn (5.19) into a scalar Riccati equation,
    I·dB*/dt = (B* + b)² − μ², μ² = b² + B_E·b; counted down from B*(T) = B_MPT(1 + σ2/I)
    (B_MPT without a velocity goal) it is x = μ(x_T + μ·th)/(μ + x_T·th), x = B* + b,
    th = tanh(μ·(T − t)/I): B*(T) = B_MPT and B* → μ − b = B_EFF as T − t grows (Fig 5.15)."""
    if problem.torque_nm or problem.position_weight_j_per_rad2 or problem.velocity_goal_rad_s:
        raise ParameterError("torque_nm", "the closed form is of the homogeneous problem: τ = 0, σ1 = 0, q̇_DES = 0")
    b, inertia = problem.friction_nms_rad, problem.inertia_kg_m2
    shown = behaviours(problem)
    mu = math.sqrt(b * b + shown.b_e * b)
    terminal = shown.b_mpt * (1.0 + problem.velocity_weight_j_s2_per_rad2 / inertia) + b
    th = np.tanh(mu * np.asarray(countdown_s, dtype=np.float64) / inertia)
    return mu * (terminal + mu * th) / (mu + terminal * th) - b


def constant_damping(problem: ServoProblem, damping_nms_rad: float) -> dict[str, float]:
    """E (5.15) and J (5.21) of the constant behaviour i = −B·q̇/k (5.14) over the horizon,
    exactly: {"energy_j", "cost_j", "position_rad", "velocity_rad_s"} (the last two at T)."""
    if not damping_nms_rad >= 0.0:
        raise ParameterError("damping_nms_rad", f"must be ≥ 0, got {damping_nms_rad!r}")
    inertia, k = problem.inertia_kg_m2, problem.torque_constant_nm_per_a
    system = np.zeros((3, 3))  # (q, q̇, 1)
    system[0, 1] = 1.0
    system[1, 1], system[1, 2] = -(damping_nms_rad + problem.friction_nms_rad) / inertia, problem.torque_nm / inertia
    current_row = np.array([0.0, -damping_nms_rad / k, 0.0])
    start = np.array([problem.position0_rad, problem.velocity0_rad_s, 1.0])
    form = _electrical_power_form(problem, current_row, 1)
    energy_j = float(start @ _quadratic_integral(system, form, problem.horizon_s) @ start)
    end = expm(system * problem.horizon_s) @ start
    full_end = np.array([end[0], end[1], 0.0, 0.0, 1.0])
    return {"energy_j": energy_j, "cost_j": _cost(problem, energy_j, full_end),
            "position_rad": float(end[0]), "velocity_rad_s": float(end[1])}
