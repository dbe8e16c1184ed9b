"""Maximum obstacle height for a given depth (Guan, Yokoi & Tanie, ICRA 2005).

For an obstacle of depth w standing x_o ahead of the rear ankle, find the largest height h
for which three postures exist (all with the waist upright, every joint within its limits):

* **A, front leg crossing** — rear foot flat at ankle x = 0 supports; the front (swing)
  foot is over the middle of the obstacle; quasi-static CoM inside the rear foot.
* **B, rear leg crossing** — front foot flat at ankle x = s supports; the rear foot is over
  the middle of the obstacle; CoM inside the front foot.
* **D, double support** — both feet flat at 0 and s, the obstacle between them; the waist
  reaches both (the posture of phase 2).

In every posture every leg outline (thigh, shank, foot and sole boxes) keeps at least the
clearance margin from the obstacle rectangle, measured with the signed-area separation of
:mod:`signed_area`, and swing feet stay above the floor. The unknowns are h, the step length
s, x_o and the leg angles of A and B and the waist of D; h is maximised with SLSQP from
several starts (multi-start), the best feasible optimum wins.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import minimize

from feasibility_service.sagittal_model import (
    Leg, SagittalModel, build_sagittal_model, com, leg_from_hip, leg_ik_flat, leg_polygons,
    sole_points, support_leg)
from feasibility_service.signed_area import Point, polygon_separation, rectangle

DEG = math.pi / 180.0
VARIABLES = ('h', 's', 'x_o',
             'A_support_hip', 'A_support_knee', 'A_swing_hip', 'A_swing_knee', 'A_swing_ankle',
             'B_support_hip', 'B_support_knee', 'B_swing_hip', 'B_swing_knee', 'B_swing_ankle',
             'D_waist_x', 'D_waist_z')


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """Optimisation settings (stored with the database)."""

    starts: int = 10                 # multi-start initial guesses
    clearance_margin: float = 0.01   # [m] every leg box vs the obstacle
    com_margin: float = 0.01         # [m] CoM inside the support foot by at least this
    min_support_knee: float = 0.35  # [rad] stance knees stay bent (20 deg): away from the
                                    # knee singularity the whole-body controller cannot use
    max_iterations: int = 200
    tolerance: float = 1e-7
    seed: int = 0


@dataclasses.dataclass(frozen=True)
class Posture:
    """Both legs of one critical posture (support first)."""

    name: str
    support: Leg
    swing: Leg


@dataclasses.dataclass(frozen=True)
class FeasibilityResult:
    """Optimum for one depth. Distances from the rear ankle unless said otherwise [m]."""

    depth: float
    h_max: float
    step_length: float
    obstacle_distance: float     # x_o: rear ankle to the obstacle's near face
    waist_x: float               # waist x in posture A (phase 1)
    waist_z: float               # waist height in posture A
    postures: tuple[Posture, Posture, Posture]  # A, B, D
    active_constraints: tuple[str, ...]
    converged_starts: int
    success: bool
    message: str
    variables: tuple[float, ...]


class FeasibilityError(RuntimeError):
    """No feasible posture set was found for this depth."""


def obstacle_polygon(depth: float, height: float, x_near: float) -> list[Point]:
    """The obstacle rectangle in the sagittal plane (CCW)."""
    return rectangle((x_near + depth / 2.0, height / 2.0), depth / 2.0, height / 2.0)


FAR = 0.08  # [m] beyond this bounding-box gap the exact separation is not needed


def clearance(poly: Sequence[Point], obstacle: Sequence[Point]) -> float:
    """Signed separation of a link outline from the obstacle [m].

    Far apart (bounding boxes more than FAR apart), the bounding-box gap is returned: a lower
    bound of the true distance, far from any active constraint, and much cheaper.
    """
    gap_x = max(min(p[0] for p in obstacle) - max(p[0] for p in poly),
                min(p[0] for p in poly) - max(p[0] for p in obstacle))
    gap_z = max(min(p[1] for p in obstacle) - max(p[1] for p in poly),
                min(p[1] for p in poly) - max(p[1] for p in obstacle))
    gap = max(gap_x, gap_z)
    return gap if gap > FAR else polygon_separation(poly, obstacle)


def postures_from(x: Sequence[float], m: SagittalModel) -> tuple[Posture, Posture, Posture]:
    """Build the three postures from the variable vector (see :data:`VARIABLES`)."""
    s = x[1]  # step length; x[0] (h) and x[2] (x_o) do not change the postures
    a_sup = support_leg(m, 0.0, x[3], x[4])
    a_sw = leg_from_hip(m, a_sup.hip, x[5], x[6], x[7])
    b_sup = support_leg(m, s, x[8], x[9])
    b_sw = leg_from_hip(m, b_sup.hip, x[10], x[11], x[12])
    hip = (x[13], x[14])
    rear = leg_ik_flat(m, hip, (0.0, m.ankle_to_sole))
    front = leg_ik_flat(m, hip, (s, m.ankle_to_sole))
    if rear is None or front is None:  # out of reach: a stretched placeholder, penalised below
        rear = front = support_leg(m, 0.0, 0.0, 0.0)
    return (Posture('A', a_sup, a_sw), Posture('B', b_sup, b_sw), Posture('D', rear, front))


def constraint_values(x: Sequence[float], depth: float, m: SagittalModel,
                      settings: SolverSettings) -> dict[str, float]:
    """Every constraint as a named value that must be >= 0."""
    h, s, x_o = x[0], x[1], x[2]
    obstacle = obstacle_polygon(depth, h, x_o)
    margin = settings.clearance_margin
    centre = x_o + depth / 2.0
    A, B, D = postures_from(x, m)
    values: dict[str, float] = {}
    for posture in (A, B, D):
        for role, leg in (('support', posture.support), ('swing', posture.swing)):
            for link, poly in leg_polygons(m, leg).items():
                values[f'{posture.name}_{role}_{link}_clearance'] = (
                    clearance(poly, obstacle) - margin)
                if role == 'swing' and posture.name != 'D':
                    values[f'{posture.name}_swing_{link}_above_floor'] = min(p[1] for p in poly)
    # swing feet over the middle of the obstacle (two inequalities make the equality)
    for posture in (A, B):
        heel, toe = sole_points(m, posture.swing)
        mid = 0.5 * (heel[0] + toe[0])
        values[f'{posture.name}_swing_over_obstacle_lo'] = mid - centre + 1e-4
        values[f'{posture.name}_swing_over_obstacle_hi'] = centre - mid + 1e-4
    # quasi-static CoM inside the support foot
    cm = settings.com_margin
    for posture, ankle in ((A, 0.0), (B, s)):
        cx = com(m, (posture.support, posture.swing))[0]
        values[f'{posture.name}_com_front'] = ankle + m.foot_front - cm - cx
        values[f'{posture.name}_com_back'] = cx - (ankle - m.foot_back + cm)
    cx = com(m, (D.support, D.swing))[0]
    values['D_com_front'] = s + m.foot_front - cm - cx
    values['D_com_back'] = cx - (-m.foot_back + cm)
    # support ankles (foot flat) and double-support legs within the joint limits
    lo, hi = m.ankle_limits
    for name, leg in (('A_support', A.support), ('B_support', B.support),
                      ('D_rear', D.support), ('D_front', D.swing)):
        values[f'{name}_ankle_lower'] = leg.ankle_pitch - lo
        values[f'{name}_ankle_upper'] = hi - leg.ankle_pitch
    for name, leg in (('D_rear', D.support), ('D_front', D.swing)):
        values[f'{name}_hip_lower'] = leg.hip_pitch - m.hip_limits[0]
        values[f'{name}_hip_upper'] = m.hip_limits[1] - leg.hip_pitch
        values[f'{name}_knee_upper'] = m.knee_limits[1] - leg.knee
    for name, leg in (('A_support', A.support), ('B_support', B.support),
                      ('D_rear', D.support), ('D_front', D.swing)):
        values[f'{name}_knee_bent'] = leg.knee - settings.min_support_knee
    # the waist keeps one height through phases 1 and 3 (paper §III-B); phase 2 may rise
    values['AB_waist_height_lo'] = A.support.hip[1] - B.support.hip[1] + 1e-3
    values['AB_waist_height_hi'] = B.support.hip[1] - A.support.hip[1] + 1e-3
    values['D_waist_not_lower'] = x[14] - A.support.hip[1]
    reach = m.thigh + m.shank - 0.002
    hip = (x[13], x[14])
    for name, ankle_x in (('D_rear_reach', 0.0), ('D_front_reach', s)):
        values[name] = reach - math.hypot(hip[0] - ankle_x, hip[1] - m.ankle_to_sole)
    return values


def variable_bounds(m: SagittalModel) -> list[tuple[float, float]]:
    """Box bounds of every variable: joint limits, plausible ranges of h, s, x_o, waist."""
    hip, knee, ankle = m.hip_limits, m.knee_limits, m.ankle_limits
    leg = [hip, knee, hip, knee, ankle]
    return [(0.0, 0.6), (0.1, 1.0), (0.0, 0.8), *leg, *leg, (-0.2, 1.0), (0.3, 0.8)]


def initial_guesses(depth: float, m: SagittalModel, settings: SolverSettings) -> np.ndarray:
    """Postures of a person stepping over: knees up over the box, support knee bent."""
    rng = np.random.default_rng(settings.seed)
    s0 = m.foot_front + m.foot_back + depth + 0.12
    x_o0 = m.foot_front + 0.03
    base = np.array([0.05, s0, x_o0,
                     -15 * DEG, 25 * DEG, -80 * DEG, 110 * DEG, -20 * DEG,
                     -10 * DEG, 25 * DEG, 20 * DEG, 100 * DEG, -30 * DEG,
                     s0 / 2.0, 0.62])
    scale = np.array([0.02, 0.05, 0.02, 8, 10, 15, 20, 15, 8, 10, 15, 20, 15, 0, 0.03])
    scale[3:13] *= DEG
    scale[13] = 0.05
    bounds = np.array(variable_bounds(m))
    guesses = [base]
    for _ in range(settings.starts - 1):
        guesses.append(np.clip(base + scale * rng.standard_normal(len(base)),
                               bounds[:, 0], bounds[:, 1]))
    return np.array(guesses)


def solve_multistart(objective: Callable[[np.ndarray], float],
                     constraints: Callable[[np.ndarray], np.ndarray],
                     bounds: Sequence[tuple[float, float]], starts: np.ndarray,
                     settings: SolverSettings) -> tuple[np.ndarray | None, int]:
    """Minimise ``objective`` s.t. ``constraints(x) >= 0`` with SLSQP from each start.

    Returns:
        The best feasible solution (None if none) and how many starts converged feasibly.
    """
    best, best_f, converged = None, math.inf, 0
    for x0 in starts:
        res = minimize(objective, x0, method='SLSQP', bounds=bounds,
                       constraints=[{'type': 'ineq', 'fun': constraints}],
                       options={'maxiter': settings.max_iterations, 'ftol': settings.tolerance})
        feasible = np.min(constraints(res.x)) >= -1e-6
        if feasible:
            converged += 1
            if res.fun < best_f:
                best, best_f = res.x, res.fun
    return best, converged


def maximise_height(depth: float, model: SagittalModel | None = None,
                    settings: SolverSettings = SolverSettings(),
                    warm_start: Sequence[float] | None = None,
                    only_starts: np.ndarray | None = None) -> FeasibilityResult:
    """Largest steppable height for an obstacle ``depth`` [m] deep.

    Args:
        depth: obstacle depth [m].
        model: the sagittal model (default: built from the URDF).
        settings: solver settings.
        warm_start: a solution of a neighbouring depth, tried first.
        only_starts: use exactly these initial guesses instead of the generated ones.

    Raises:
        ValueError: negative or non-finite depth.
        FeasibilityError: no start converged to a feasible posture set.
    """
    if not (math.isfinite(depth) and depth >= 0.0):
        raise ValueError(f'depth must be finite and >= 0, got {depth}')
    m = model or build_sagittal_model()

    def constraints(x: np.ndarray) -> np.ndarray:
        return np.fromiter(constraint_values(x, depth, m, settings).values(), float)

    starts = initial_guesses(depth, m, settings) if only_starts is None else only_starts
    if warm_start is not None:  # the optimum of a neighbouring depth: usually one start is enough
        starts = np.vstack([np.asarray(warm_start, float), starts])
    best, converged = solve_multistart(lambda x: -x[0], constraints, variable_bounds(m),
                                       starts, settings)
    if best is None:
        raise FeasibilityError(f'no feasible stepping-over posture found for depth {depth} m '
                               f'from {settings.starts} starts')
    values = constraint_values(best, depth, m, settings)
    active = tuple(sorted(k for k, v in values.items() if abs(v) < 1e-4))
    postures = postures_from(best, m)
    return FeasibilityResult(
        depth=depth, h_max=float(best[0]), step_length=float(best[1]),
        obstacle_distance=float(best[2]), waist_x=float(postures[0].support.hip[0]),
        waist_z=float(postures[0].support.hip[1]), postures=postures,
        active_constraints=active, converged_starts=converged, success=True,
        message=f'{converged}/{len(starts)} starts converged', variables=tuple(best))
