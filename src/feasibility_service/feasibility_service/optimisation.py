"""Maximum obstacle height for a given depth (Guan, Yokoi & Tanie, ICRA 2005), for the
motion the step-over planner executes.

For an obstacle of depth w standing x_o ahead of the rear ankle (feet side by side before,
the front foot lands s ahead), find the largest height h for which every critical moment of
the planned motion has a posture (waist upright, every pitch joint within its limits, the
thigh at most horizontal, every leg within ``reach_ratio`` of its length):

* phase 1, single support on the rear foot (ankle x = 0), the CoM held ``com_bias`` ahead of
  its sole centre (the planner's reference), the upper body at ``lean_phase1``:
  **F2** the front foot at the planner's control point f2 (its outline ``gap_x`` before the
  near face and ``gap_z`` above the top), **A** the top of the swing path's arch (midway
  between f2 and f3, ``arch_height`` above them), **F3** at f3 (``gap_x`` after the far
  face); these three share one waist height, the crossing height;
  **L** the landing: the front foot flat at x = s, the waist lower if it must be, and at
  the same waist height the legs spanning s + ``reach_reserve`` with the CoM held
  (``L_reserve``: the planner's reach table);
* phase 2, **D**: both feet flat, the waist anywhere not lower than the crossing height,
  the CoM over the support;
* phase 3, single support on the front foot, the CoM ``com_bias`` behind its sole centre,
  the upper body at ``lean_phase3``:
  **T** the take-off of the rear foot (flat at x = 0; ``T_reserve`` as L_reserve), then
  **G2**, **B**, **G3** as F2, A, F3 for the rear foot, at the crossing height again.

In every posture every box of both legs keeps ``clearance_margin`` (the planner's safety
margin) from the obstacle rectangle, measured with the signed-area separation of
:mod:`signed_area`, and swing feet stay above the floor. h is maximised with SLSQP from
several starts (multi-start); the best feasible optimum wins. What this model leaves out,
the planner still checks (the swept path between the postures); see the README.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import numpy as np

from feasibility_service.sagittal_model import (
    Leg, SagittalModel, build_sagittal_model, com, foot_extent, leg_from_hip, leg_ik,
    leg_polygons, support_leg)
from feasibility_service.signed_area import Point, polygon_separation, rectangle

DEG = math.pi / 180.0
# phase 1 / phase 3 single-support postures with the swing foot at a control point:
# name, control point ('f2' before the box, 'f3' after it), support
CONTROL_POSTURES = (('F2', 'f2', 'rear'), ('F3', 'f3', 'rear'),
                    ('G2', 'f2', 'front'), ('G3', 'f3', 'front'))
VARIABLES = ('h', 's', 'x_o',
             'A_support_hip', 'A_support_knee', 'A_swing_hip', 'A_swing_knee', 'A_swing_ankle',
             'B_support_hip', 'B_support_knee', 'B_swing_hip', 'B_swing_knee', 'B_swing_ankle',
             'D_waist_x', 'D_waist_z', 'L_waist_x', 'L_waist_z', 'T_waist_x', 'T_waist_z',
             *(f'{name}_{v}' for name, _, _ in CONTROL_POSTURES
               for v in ('waist_x', 'sole_angle')),
             'L_reserve_waist_x', 'T_reserve_waist_x')
INDEX = {name: i for i, name in enumerate(VARIABLES)}
MOMENTS = ('F2', 'A', 'F3', 'L', 'D', 'T', 'G2', 'B', 'G3')   # in the order they happen


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """Optimisation settings and the planner's motion rules (stored with the database; the
    step-over planner takes its defaults from here, so both use one set of numbers)."""

    starts: int = 10                 # multi-start initial guesses
    clearance_margin: float = 0.015  # [m] every leg box vs the obstacle (planner's margin)
    com_margin: float = 0.01         # [m] the CoM anywhere over a sole, this far in: the
                                     # older model, kept for --ablation (the CoM is held
                                     # at com_bias, within com_tolerance, in this one)
    com_bias: float = 0.06           # [m] single support: CoM this far from the sole centre,
                                     # towards the swing foot's landing
    com_tolerance: float = 0.0001    # [m] ... within this (the planner holds it exactly)
    reach_ratio: float = 0.96        # legs never stretch beyond this part of their length
    # the upper body moves the CoM (sagittal_model.LEAN_BACK / LEAN_FORWARD), midway in
    # phase 2. Forward while the front foot supports: the waist stays further back, towards
    # the rising rear foot (h_max(50 mm) 161 -> 210 mm). Back while the rear foot supports:
    # the waist goes forward, over the rising thigh (h_max +1.5 mm; the planner's swept
    # path keeps the thigh below the horizontal 5 mm higher).
    lean_phase1: float = -1.0
    lean_phase3: float = 1.0
    gap_x: float = 0.03              # [m] x', x'': foot outline to the faces at f2 / f3
    gap_z: float = 0.03              # [m] z', z'': foot outline above the top at f2 / f3
                                     # (0.04 kept the planner from 50 x 200 mm: its arch put
                                     # the thigh 0.03 rad past the horizontal)
    front_heel_gap: float = 0.015    # [m] the landed front foot's heel at least this far
                                     # from the far face: the planner moves x_o off eq. (1)
                                     # up to there when a straddle needs it (x_o free below;
                                     # 30 mm and x_o by eq. (1): h_max(50 mm) 205.0 mm)
    arch_height: float = 0.02        # [m] the swing path's arch above f2, f3 (A, B): the
                                     # least the planner's eq. (2) path makes at its speed
                                     # limit (StepOverPlanner._swing)
    max_waist_height: float = 0.65   # [m] waist above the floor at most (half-sitting's 0.649)
    min_waist_height: float = 0.46   # [m] ... and at least (the deepest squat)
    reach_reserve: float = 0.03      # [m] landing and take-off legs span this much more
                                     # than the step (the swing path overshoots)
    control_reserve: float = 0.01    # [m] swing legs reach the control points f2, f3 this
                                     # much short of their reach (the path arches about them)
    # the critical moments modelled (all of them; fewer only to measure what each one costs,
    # scripts/build_feasibility_db.py --ablation), and whether x_o is eq. (1)'s (the front
    # heel then exactly front_heel_gap from the far face) or free
    moments: tuple[str, ...] = MOMENTS
    x_o_by_eq1: bool = False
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
    postures: dict[str, Posture]  # by name (see the module docstring)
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


def _leg_to(m: SagittalModel, hip: Point, ankle: Point, foot_angle: float) -> Leg:
    """The leg from ``hip`` to ``ankle``; out of reach, the leg stretched towards it (the
    reach constraint then reads negative and the optimiser moves back)."""
    dx, dz = ankle[0] - hip[0], ankle[1] - hip[1]
    d, longest = math.hypot(dx, dz), 0.999 * (m.thigh + m.shank)
    if d > longest:
        ankle = (hip[0] + dx * longest / d, hip[1] + dz * longest / d)
    return leg_ik(m, hip, ankle, foot_angle)


def control_point(m: SagittalModel, depth: float, h: float, x_o: float, point: str,
                  alpha: float, settings: SolverSettings) -> Point:
    """The ankle (x, z) of the planner's control point f2 or f3 for sole angle α: the foot
    outline ``gap_x`` before the near face (f2) or after the far face (f3), ``gap_z`` above
    the top."""
    x_min, x_max, z_min = foot_extent(m, alpha)
    x = x_o - settings.gap_x - x_max if point == 'f2' else x_o + depth + settings.gap_x - x_min
    return (x, h + settings.gap_z - z_min)


def postures_from(x: Sequence[float], depth: float, m: SagittalModel,
                  settings: SolverSettings) -> dict[str, Posture]:
    """Every critical posture from the variable vector (see :data:`VARIABLES` and the
    module docstring), support leg first."""
    v = {name: x[i] for name, i in INDEX.items()}
    h, s, x_o, z0 = v['h'], v['s'], v['x_o'], m.ankle_to_sole
    out = {}
    a_sup = support_leg(m, 0.0, v['A_support_hip'], v['A_support_knee'])
    out['A'] = Posture('A', a_sup, leg_from_hip(m, a_sup.hip, v['A_swing_hip'],
                                                 v['A_swing_knee'], v['A_swing_ankle']))
    b_sup = support_leg(m, s, v['B_support_hip'], v['B_support_knee'])
    out['B'] = Posture('B', b_sup, leg_from_hip(m, b_sup.hip, v['B_swing_hip'],
                                                 v['B_swing_knee'], v['B_swing_ankle']))
    crossing = a_sup.hip[1]
    for name, support_x in (('D', 0.0), ('L', 0.0), ('T', s)):
        hip = (v[f'{name}_waist_x'], v[f'{name}_waist_z'])
        out[name] = Posture(name, _leg_to(m, hip, (support_x, z0), 0.0),
                            _leg_to(m, hip, (s - support_x, z0), 0.0))
    for name, point, support in CONTROL_POSTURES:
        hip = (v[f'{name}_waist_x'], crossing)
        alpha = v[f'{name}_sole_angle']
        ankle = control_point(m, depth, h, x_o, point, alpha, settings)
        out[name] = Posture(name, _leg_to(m, hip, (0.0 if support == 'rear' else s, z0), 0.0),
                            _leg_to(m, hip, ankle, alpha))
    return out


def reserve_postures(x: Sequence[float], m: SagittalModel,
                     settings: SolverSettings) -> dict[str, Posture]:
    """The landing (L) and take-off (T) stretched by ``reach_reserve``: the same waist
    height, the swing foot that much further out, the waist where it holds the CoM."""
    v = {name: x[i] for name, i in INDEX.items()}
    s, z0, r = v['s'], m.ankle_to_sole, settings.reach_reserve
    out = {}
    for name, support_x, swing_x in (('L', 0.0, s + r), ('T', s, -r)):
        hip = (v[f'{name}_reserve_waist_x'], v[f'{name}_waist_z'])
        out[f'{name}_reserve'] = Posture(f'{name}_reserve', _leg_to(m, hip, (support_x, z0), 0.0),
                                         _leg_to(m, hip, (swing_x, z0), 0.0))
    return out


def _leg_within_limits(values: dict[str, float], key: str, leg: Leg, m: SagittalModel,
                       reach: float) -> None:
    """A leg's reach and pitch-joint limit constraints, as ``key``_... values."""
    values[f'{key}_reach'] = reach - math.dist(leg.hip, leg.ankle)
    for joint, (lo, hi) in (('hip_pitch', m.hip_limits), ('knee', m.knee_limits),
                            ('ankle_pitch', m.ankle_limits)):
        values[f'{key}_{joint}_lower'] = getattr(leg, joint) - lo
        values[f'{key}_{joint}_upper'] = hi - getattr(leg, joint)


def _com_held(values: dict[str, float], key: str, posture: Posture, moment: str, s: float,
              m: SagittalModel, settings: SolverSettings) -> None:
    """The CoM where the planner holds it at ``moment``, within ``com_tolerance`` (the
    support's margin follows from the bias)."""
    target = com_targets(m, s, settings)[moment]
    cx = com(m, (posture.support, posture.swing), moment_lean(moment, settings))[0]
    values[f'{key}_com_lo'] = cx - target + settings.com_tolerance
    values[f'{key}_com_hi'] = target - cx + settings.com_tolerance


def com_targets(m: SagittalModel, s: float, settings: SolverSettings) -> dict[str, float]:
    """The CoM x the planner holds in each posture: ``com_bias`` ahead of the rear sole's
    centre in phase 1, behind the front one's in phase 3, midway in phase 2."""
    centre = (m.foot_front - m.foot_back) / 2.0
    rear, front = centre + settings.com_bias, s + centre - settings.com_bias
    return {'A': rear, 'F2': rear, 'F3': rear, 'L': rear, 'D': 0.5 * (rear + front),
            'T': front, 'G2': front, 'G3': front, 'B': front}


def moment_lean(name: str, settings: SolverSettings) -> float:
    """The upper body's lean in a critical moment (phase 1, 3, or midway in phase 2)."""
    if name == 'D':
        return 0.5 * (settings.lean_phase1 + settings.lean_phase3)
    return settings.lean_phase1 if name in ('F2', 'A', 'F3', 'L') else settings.lean_phase3


def constraint_values(x: Sequence[float], depth: float, m: SagittalModel,
                      settings: SolverSettings) -> dict[str, float]:
    """Every constraint as a named value that must be >= 0."""
    v = {name: x[i] for name, i in INDEX.items()}
    h, s, x_o = v['h'], v['s'], v['x_o']
    obstacle = obstacle_polygon(depth, h, x_o)
    margin = settings.clearance_margin
    postures = postures_from(x, depth, m, settings)
    reach = settings.reach_ratio * (m.thigh + m.shank)
    values: dict[str, float] = {}
    moments = settings.moments
    for name, posture in postures.items():
        if name not in moments:
            continue
        for role, leg in (('support', posture.support), ('swing', posture.swing)):
            key = f'{name}_{role}'
            for box, poly in leg_polygons(m, leg).items():
                values[f'{key}_{box}_clearance'] = clearance(poly, obstacle) - margin
                if role == 'swing' and name not in 'DLT':
                    values[f'{key}_{box}_above_floor'] = min(p[1] for p in poly)
            reserve = settings.control_reserve if role == 'swing' and name[0] in 'FG' else 0.0
            _leg_within_limits(values, key, leg, m, reach - reserve)
        _com_held(values, name, posture, name, s, m, settings)
    # the swing feet of A and B at the top of the arch that the planner's path (eq. 2)
    # makes between f2 and f3: midway between them in x, ``arch_height`` above the higher,
    # the sole turned midway between their angles
    for name, (first, second) in (('A', ('F2', 'F3')), ('B', ('G2', 'G3'))):
        a2, a3 = postures[first].swing, postures[second].swing
        swing = postures[name].swing
        mid = 0.5 * (a2.ankle[0] + a3.ankle[0])
        values[f'{name}_arch_x_lo'] = swing.ankle[0] - mid + 1e-3
        values[f'{name}_arch_x_hi'] = mid - swing.ankle[0] + 1e-3
        values[f'{name}_arch_height'] = (swing.ankle[1] - max(a2.ankle[1], a3.ankle[1])
                                         - settings.arch_height)
        turn = swing.foot_angle - 0.5 * (a2.foot_angle + a3.foot_angle)
        values[f'{name}_arch_sole_lo'] = turn + 0.02
        values[f'{name}_arch_sole_hi'] = 0.02 - turn
    # the feet on the floor keep x', x'' from the faces (the planner's f1 and f4)
    values['rear_toe_gap'] = x_o - m.foot_front - settings.gap_x
    values['front_heel_gap'] = s - m.foot_back - settings.front_heel_gap - (x_o + depth)
    # ... and x_o is eq. (1)'s for h = h_max: the far face x'' behind the front heel
    if settings.x_o_by_eq1:
        values['x_o_by_eq1'] = 1e-4 - values['front_heel_gap']
    # the landing and take-off legs could span the step plus the reserve at the same waist
    # height, the CoM held as at the moment itself (the planner's reach table)
    for name, posture in reserve_postures(x, m, settings).items():
        if name[0] in moments:
            for role, leg in (('support', posture.support), ('swing', posture.swing)):
                _leg_within_limits(values, f'{name}_{role}', leg, m, reach)
            _com_held(values, name, posture, name[0], s, m, settings)
    # one crossing height (A; the control postures use it by construction); the landing
    # and the take-off no higher; phase 2 between the higher of those and 0.10 m above
    crossing = postures['A'].support.hip[1]
    values['B_waist_height_lo'] = postures['B'].support.hip[1] - crossing + 1e-3
    values['B_waist_height_hi'] = crossing - postures['B'].support.hip[1] + 1e-3
    values['crossing_waist_not_too_high'] = settings.max_waist_height - crossing
    for name in 'LT':
        if name in moments:
            values[f'{name}_waist_not_above_crossing'] = crossing - v[f'{name}_waist_z']
            values[f'{name}_waist_not_too_low'] = v[f'{name}_waist_z'] - settings.min_waist_height
    low = max([v[f'{n}_waist_z'] for n in 'LT' if n in moments] or [crossing])
    values['D_waist_not_lower'] = v['D_waist_z'] - low
    values['D_waist_raise_at_most_100mm'] = low + 0.10 - v['D_waist_z']
    return values


def variable_bounds(m: SagittalModel) -> list[tuple[float, float]]:
    """Box bounds of every variable: joint limits, plausible ranges of the rest."""
    hip, knee, ankle = m.hip_limits, m.knee_limits, m.ankle_limits
    leg = [hip, knee, hip, knee, ankle]
    waist = [(-0.3, 1.0), (0.3, 0.8)]
    bounds = [(0.0, 0.6), (0.1, 1.0), (0.0, 0.8), *leg, *leg, *waist, *waist, *waist]
    for _ in CONTROL_POSTURES:
        bounds += [(-0.3, 1.0), (-0.6, 1.0)]
    return bounds + [waist[0], waist[0]]


def initial_guesses(depth: float, m: SagittalModel, settings: SolverSettings) -> np.ndarray:
    """Postures of a person stepping over a low box: knees up, waist over the support."""
    rng = np.random.default_rng(settings.seed)
    s0 = m.foot_front + m.foot_back + depth + 0.10
    x_o0 = m.foot_front + settings.gap_x + 0.02
    c = (m.foot_front - m.foot_back) / 2.0
    rear, front = c + settings.com_bias, s0 + c - settings.com_bias
    base = {'h': 0.05, 's': s0, 'x_o': x_o0,
            'A_support_hip': -15 * DEG, 'A_support_knee': 45 * DEG, 'A_swing_hip': -80 * DEG,
            'A_swing_knee': 110 * DEG, 'A_swing_ankle': -20 * DEG,
            'B_support_hip': -15 * DEG, 'B_support_knee': 45 * DEG, 'B_swing_hip': 20 * DEG,
            'B_swing_knee': 100 * DEG, 'B_swing_ankle': -30 * DEG,
            'D_waist_x': s0 / 2.0, 'D_waist_z': 0.55, 'L_waist_x': rear, 'L_waist_z': 0.52,
            'T_waist_x': front, 'T_waist_z': 0.52, 'L_reserve_waist_x': rear,
            'T_reserve_waist_x': front}
    for name, _, support in CONTROL_POSTURES:
        base[f'{name}_waist_x'] = rear if support == 'rear' else front
        base[f'{name}_sole_angle'] = 0.2
    base = np.array([base[name] for name in VARIABLES])
    scale = np.full(len(VARIABLES), 0.02)
    for i, name in enumerate(VARIABLES):
        if name.startswith(('A_', 'B_')) or name.endswith('sole_angle'):
            scale[i] = 10 * DEG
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
    # imported here: scipy.optimize takes 0.8 s of CPU to import, and the feasibility server
    # and the step-over planner import this module but answer from the database
    from scipy.optimize import minimize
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
    postures = postures_from(best, depth, m, settings)
    return FeasibilityResult(
        depth=depth, h_max=float(best[0]), step_length=float(best[1]),
        obstacle_distance=float(best[2]), waist_x=float(postures['A'].support.hip[0]),
        waist_z=float(postures['A'].support.hip[1]), postures=postures,
        active_constraints=active, converged_starts=converged, success=True,
        message=f'{converged}/{len(starts)} starts converged', variables=tuple(best))
