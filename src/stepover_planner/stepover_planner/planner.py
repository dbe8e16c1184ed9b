"""The step-over planner (paper §III-B), ROS-free: from an obstacle, the feasibility answer
and where the robot stands to one whole-body plan with its numbers.

Sequence (feet side by side at the start, the left foot crosses first):

1. ``approach``: feet-together steps (left, then right beside it) until the ankles are x_o
   behind the obstacle's near face (eq. 1; another x_o where eq. (1)'s leaves the landing or
   the take-off too near the box, see ``StepOverPlanner._choose_straddle``), each step a CoM
   transfer, a low swing and a transfer back.
2. ``prepare``: CoM onto the rear (right) foot while the waist lowers to the step-over height.
3. ``phase1_front_foot``: single support on the right foot; the left foot follows the 4-3-4
   path of eq. (2) through f1..f4, |f1 f4| = s_l.
4. ``phase2_transfer``: double support; the CoM moves to the front foot through a middle
   control point (two quartics), the waist rising in the middle when the legs need it.
5. ``phase3_rear_foot``: single support on the left foot; the right foot crosses along its
   own 4-3-4 path and lands s_l further, beside the left foot (this is the closing step that
   brings the feet together).
6. ``closing``: CoM back between the feet, waist back to the standing height.

The control points f2, f3 keep the gaps x', z' (before the obstacle) and x'', z'' (after it)
between the foot outline and the obstacle; the sole angles α2, α3 are chosen among those the
leg can reach from the waist (sagittal leg inverse kinematics within the joint limits), for
the largest leg clearance. The waist x follows from the CoM references: at every sample the
quasi-static CoM of the sagittal model (the one the feasibility analysis uses) is put on its
reference by moving the waist. The whole motion is then checked: every leg outline (thigh,
knee, shank, ankle, foot, sole) of both legs against the obstacle rectangle; plans whose minimum clearance
is below the safety margin are rejected, after trying larger vertical gaps.

Step length and waist come from the feasibility database (eq. 1, eq. 3), which models this
motion (``feasibility_service.optimisation``; the margins, gaps and reach are its
``SolverSettings``). **Deviation from the paper (documented in the README):** the waist is
not constant: high while a foot crosses, lower at the landing and the take-off (the highest
that spans the step with the CoM held and clears the box), following the swing foot's
height in between, and lower still for the samples where the swing path arches or
overshoots beyond what the legs reach.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time

import numpy as np

from hrp2_description.quaternion import quat_xyzw_yaw
from feasibility_service.database import FeasibilityAnswer as Feasibility
from feasibility_service.optimisation import SolverSettings
from feasibility_service.sagittal_model import (
    LEAN_JOINTS, LEG_BOXES, Legs, SagittalModel, build_sagittal_model, foot_extent,
    lean_angles, legs_com, legs_ik, legs_polygons, legs_within_limits, upper_body_at)
from feasibility_service.signed_area import (
    polygon_min_separation, polygon_separation_batch, rectangle)
from hrp2_description.world_constants import CONTROL_PERIOD_S
from hrp2_tasks.plan import SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT, Plan
from hrp2_tasks.start_state import StartState
from stepover_planner.foot_trajectory import PiecewisePolynomial, solve_434, solve_piecewise
from stepover_planner.step_geometry import obstacle_distance, phase1_waist, step_length


LEG_KNEE_BOXES = ('thigh', 'knee', 'knee_45', 'shank')   # the leg above the ankle
MOTION = SolverSettings()
COM_PER_HIP = 0.85   # d(CoM x)/d(waist x) with the ankles held (0.84..0.87 measured)
# a clearance this close to the safety margin keeps it: the database lets the landed front
# heel stand exactly the margin from the far face, and the swept check of that sole reads
# it a rounding error short (200 x 60 mm: 14.9999... mm)
MARGIN_ROUNDING_M = 1e-9


class PlanningError(ValueError):
    """The step-over cannot be planned; the message says why, with numbers."""


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Planner settings (units in the names)."""

    dt: float = CONTROL_PERIOD_S        # plan sample period [s]
    # the motion rules the feasibility database models (one set of numbers, its settings)
    gap_x: float = MOTION.gap_x         # x', x'': foot to obstacle face at f2 / f3 [m]
    front_heel_gap_m: float = MOTION.front_heel_gap  # landed front heel to the far face, at
                                                     # least (eq. (1) puts it at gap_x)
    gap_z: float = MOTION.gap_z         # z', z'': foot above the obstacle top at f2 / f3 [m]
    gap_z_step: float = 0.02            # raise z', z'' by this when the sweep is too close
    gap_z_tries: int = 4
    step_length_decrement_m: float = 0.01   # shorter steps tried when a longer one fails
    obstacle_distance_step_m: float = 0.005  # x_o grid searched when eq. (1)'s x_o fails a
                                             # straddle (see _choose_straddle)
    safety_margin_m: float = MOTION.clearance_margin  # least swept clearance of a plan [m]
    reach_ratio: float = MOTION.reach_ratio  # legs never stretch beyond this part of their length
    min_waist_height_m: float = MOTION.min_waist_height  # deepest squat allowed [m]
    max_waist_height_m: float = MOTION.max_waist_height  # crossing waist at most this high
    reach_reserve_m: float = MOTION.reach_reserve  # landing reach kept in reserve [m]
    control_reserve_m: float = MOTION.control_reserve  # ... and at the control points [m]
    com_bias_m: float = MOTION.com_bias  # single support: CoM this far from the sole centre,
                                        # towards the swing foot's landing
    lean_phase1: float = MOTION.lean_phase1  # the upper body's lean while the rear foot
    lean_phase3: float = MOTION.lean_phase3  # supports, and while the front one does
    sole_centre_y_m: float = 0.0095     # sole centre outside the ankle (inner 56, outer 75 mm)
    approach_step_m: float = 0.15       # longest approach step
    approach_lift_m: float = 0.03
    max_approach_m: float = 2.0         # obstacles further than this are refused
    shift_s: float = 1.5                # CoM transfers between the feet
    approach_swing_s: float = 1.2
    prepare_s: float = 2.5
    swing_s: float = 4.0                # phases 1 and 3 (longer where the leg follows only a
                                        # faster path: StepOverPlanner._swing)
    max_swing_speed_m_s: float = 0.7    # eq. (2) interior times faster than this are not used
    transfer_s: float = 5.0             # phase 2
    closing_s: float = 2.5
    settle_s: float = 1.0               # hold before each single-support phase
    check_period_s: float = 0.04        # waist solve and clearance check sampling
    waist_raise_tries: tuple[float, ...] = (0.0, 0.05, 0.10)  # phase-2 waist raise [m]
    waist_high_offsets_m: tuple[float, ...] = (-0.06, 0.0, 0.05)  # crossing height below eq. 3
    sole_angles: tuple[float, ...] = tuple(np.round(np.linspace(-0.5, 0.9, 29), 4))  # [rad]
    feet_aligned_tolerance_m: float = 0.02
    cancel_lead_s: float = 1.0          # a cancel goes on this long before it plays back
    stance_swing_s: float = 2.0         # the front foot back beside the rear one
    stance_lift_m: float = 0.03         # its lift on the way
    max_yaw_rad: float = math.radians(5.0)


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """Box on the floor: extents [m] and the centre of its bottom face (world)."""

    depth: float
    height: float
    width: float
    x: float
    y: float = 0.0
    yaw: float = 0.0

    @property
    def near_x(self) -> float:
        """x of the face the robot meets first."""
        return self.x - self.depth / 2.0

    @property
    def far_x(self) -> float:
        """x of the face behind it."""
        return self.x + self.depth / 2.0

    def outline(self) -> list:
        """Sagittal (x, z) rectangle, counter-clockwise."""
        return rectangle((self.x, self.height / 2.0), self.depth / 2.0, self.height / 2.0)


@dataclasses.dataclass
class SwingPath:
    """One foot's crossing: control points (ankle x, ankle z, sole angle α) and the paths."""

    foot: str                        # 'left' | 'right'
    phase: str
    times: np.ndarray                # t1..t4 from the start of the phase [s]
    points: np.ndarray               # (4, 3): x, z, α of the ankle at f1..f4
    x: PiecewisePolynomial
    z: PiecewisePolynomial
    alpha: PiecewisePolynomial
    t_start: float                   # start of the phase in the plan [s]

    def sample(self, t: np.ndarray) -> np.ndarray:
        """(len(t), 3): ankle x, z and α at phase times ``t`` [s]."""
        return np.stack([self.x.evaluate(t), self.z.evaluate(t), self.alpha.evaluate(t)],
                        axis=1)


@dataclasses.dataclass
class StepOverPlan:
    """A plan and the numbers behind it."""

    plan: Plan
    obstacle: Obstacle
    step_length: float               # s_l used [m]
    step_length_database: float      # (s_vo1 + s_vo2) / 2 [m]
    obstacle_distance: float         # x_o used: eq. (1)'s, or the straddles' choice [m]
    waist_eq3: tuple[float, float]   # eq. (3): waist x displacement and height [m]
    waist_height: float              # crossing height in phases 1 and 3 [m]
    waist_low: float                 # landing height for the long reach [m]
    waist_takeoff: float             # take-off height of the rear foot [m]
    waist_raise: float               # extra height in the middle of phase 2 [m]
    gap_z: float                     # z', z'' used [m]
    swings: list[SwingPath]
    phases: list[tuple[str, float, float]]  # name, start, end [s]
    min_clearance: float             # swept legs vs obstacle [m]
    min_clearance_at: str            # phase and link of the minimum
    min_floor_clearance: float       # swing soles above the floor after lift-off [m]
    approach_steps: int
    attempts: int                    # (step, waist, gap) combinations tried
    planning_time_s: float

    @property
    def duration(self) -> float:
        """Plan length [s]."""
        return self.plan.duration

    def summary(self) -> dict:
        """Numbers for reports and service answers."""
        return {
            'step_length_m': self.step_length, 'step_length_database_m': self.step_length_database,
            'obstacle_distance_m': self.obstacle_distance,
            'waist_eq3_x_m': self.waist_eq3[0], 'waist_eq3_z_m': self.waist_eq3[1],
            'waist_height_m': self.waist_height, 'waist_low_m': self.waist_low,
            'waist_takeoff_m': self.waist_takeoff,
            'waist_raise_m': self.waist_raise, 'attempts': self.attempts,
            'gap_z_m': self.gap_z, 'planned_min_clearance_m': self.min_clearance,
            'planned_min_clearance_at': self.min_clearance_at,
            'min_floor_clearance_m': self.min_floor_clearance,
            'approach_steps': self.approach_steps, 'duration_s': self.duration,
            'planning_time_s': self.planning_time_s,
            'phases': [{'name': n, 'start_s': a, 'end_s': b} for n, a, b in self.phases],
            'control_points': {s.foot: {'times_s': s.times.tolist(),
                                        'ankle_x_z_alpha': s.points.tolist()}
                               for s in self.swings},
        }


@functools.lru_cache(maxsize=8)
def _path_matrices(duration: float) -> list:
    """For each candidate (t2, t3): the times, the (81, 4) map from control values to path
    samples (eq. 2 is linear in f1..f4) and the samples strictly between t2 and t3."""
    grid = np.linspace(0.15, 0.45, 7)
    tt = np.linspace(0.0, duration, 81)
    out = []
    for r2 in grid:
        for r3 in grid:
            times = np.array([0.0, r2 * duration, (1.0 - r3) * duration, duration])
            E = np.column_stack([solve_434(times, np.eye(4)[j]).evaluate(tt) for j in range(4)])
            out.append((times, E, (tt > times[1]) & (tt < times[2])))
    return out


def _take(legs: Legs, mask: np.ndarray) -> Legs:
    """The postures of ``legs`` where ``mask`` is true."""
    return Legs(*(getattr(legs, f.name)[mask] for f in dataclasses.fields(Legs)))


def _quat_pitch(alpha: np.ndarray) -> np.ndarray:
    alpha = np.asarray(alpha, float)
    return np.stack([np.zeros_like(alpha), np.sin(alpha / 2), np.zeros_like(alpha),
                     np.cos(alpha / 2)], axis=-1)


def _posture(lean: np.ndarray) -> dict:
    """The plan's upper-body posture for a lean per sample (none when it never leans)."""
    if not np.any(lean):
        return {}
    return {'posture_joints': LEAN_JOINTS, 'posture': lean_angles(lean)}


def _smooth(tau: np.ndarray) -> np.ndarray:
    """Quintic 10τ³ − 15τ⁴ + 6τ⁵: zero velocity and acceleration at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def _descent(swing: 'SwingPath', t: np.ndarray, floor_z: float, after_f3: bool) -> np.ndarray:
    """How far down between the crossing height and the floor a swing foot is at phase
    times ``t``, 0..1, smoothed and monotone: after f3 (the landing: 0 until f3, 1 on the
    floor) or before f2 (the take-off: 1 on the floor, 0 from f2 on). The waist follows it
    between its crossing and its landing (take-off) heights, so that the leg is never
    asked to reach a high foot from a low waist or a low foot from a high one."""
    t = np.asarray(t, float)
    z = swing.z.evaluate(t)
    top = swing.points[2 if after_f3 else 1, 1]
    part = np.clip((top - z) / max(top - floor_z, 1e-9), 0.0, 1.0)
    if after_f3:
        part = np.where(t >= swing.times[2], part, 0.0)
        part = np.maximum.accumulate(part)
    else:
        part = np.where(t <= swing.times[1], part, 0.0)
        part = np.minimum.accumulate(part)
    return _smooth(part)


@dataclasses.dataclass
class _Segment:
    """Per-sample references of one stretch of the plan (sagittal + lateral)."""

    name: str
    support: np.ndarray          # (n,)
    com_xy: np.ndarray           # (n, 2)
    waist_z: np.ndarray          # (n,)
    ankles: dict                 # 'left'/'right' -> (n, 3): ankle x, ankle z, α
    lean: np.ndarray             # (n,) the upper body's lean (sagittal_model.LEAN_BACK)


class StepOverPlanner:
    """Plans step-overs for the robot of ``hrp2_description`` (see module docstring)."""

    def __init__(self, config: PlannerConfig = PlannerConfig()) -> None:
        self.config = config
        self.m: SagittalModel = build_sagittal_model()
        self.reach = config.reach_ratio * (self.m.thigh + self.m.shank)
        self.sole_centre_x = (self.m.foot_front - self.m.foot_back) / 2.0  # ahead of the ankle
        self._reach: tuple | None = None
        self._extents: np.ndarray | None = None
        self._postures: dict = {}       # see _straddle_postures

    # -- geometry helpers ----------------------------------------------------------------
    def _hips_for_com(self, com_x, hip_z, stance, swing, lean=0.0):
        """Waist (hip) x whose quasi-static CoM x is ``com_x``, for N samples at once (secant),
        the upper body at ``lean`` (one value or (N,)).

        Returns:
            hip x (N,), (stance legs, swing legs), CoM z (N,), converged and reachable (N,).
        """
        hip_z = np.asarray(hip_z, float)
        upper = upper_body_at(self.m, np.broadcast_to(lean, (len(hip_z),)))

        def f(hx):
            hip = np.column_stack([hx, hip_z])
            a = legs_ik(self.m, hip, stance[:, :2], stance[:, 2])
            b = legs_ik(self.m, hip, swing[:, :2], swing[:, 2])
            c = legs_com(self.m, a, b, upper=upper)
            return c[:, 0] - com_x, (a, b), c[:, 1]
        x0 = np.asarray(com_x, float) - 0.02
        f0, _, _ = f(x0)
        x1 = x0 - f0 / COM_PER_HIP
        for _ in range(10):
            f1, legs, cz = f(x1)
            if np.all(np.abs(f1) < 1e-5):
                break
            step = np.where(np.abs(f1 - f0) > 1e-12, f1 * (x1 - x0) / np.where(
                np.abs(f1 - f0) > 1e-12, f1 - f0, 1.0), 0.0)
            x0, f0, x1 = x1, f1, x1 - step
        else:
            f1, legs, cz = f(x1)
        ok = (np.abs(f1) < 1e-3) & legs[0].reachable & legs[1].reachable
        return x1, legs, cz, ok

    LINKS = LEG_BOXES

    def _limit_margin(self, legs: Legs) -> np.ndarray:
        """Smallest distance of each posture's pitch joints to their limits [rad], (N,)."""
        m = self.m
        return np.min([legs.hip_pitch - m.hip_limits[0], m.hip_limits[1] - legs.hip_pitch,
                       legs.knee - m.knee_limits[0], m.knee_limits[1] - legs.knee,
                       legs.ankle_pitch - m.ankle_limits[0], m.ankle_limits[1] - legs.ankle_pitch],
                      axis=0)

    def _com_target(self, ankle_x: float, ankle_y: float, side: str, bias: float) -> np.ndarray:
        """CoM (x, y) over the centre of one sole, ``bias`` ahead of it [m]."""
        sign = 1.0 if side == 'left' else -1.0
        return np.array([ankle_x + self.sole_centre_x + bias,
                         ankle_y + sign * self.config.sole_centre_y_m])

    def _soles_centre(self, lx: float, ly: float, rx: float, ry: float) -> np.ndarray:
        """(x, y) midway between the two sole centres (ankle positions given)."""
        return 0.5 * (self._com_target(lx, ly, 'left', 0.0) + self._com_target(rx, ry, 'right',
                                                                               0.0))

    # -- step length and waist height ----------------------------------------------------
    def double_support_reach(self, waist_z, bias: float, takeoff: bool) -> np.ndarray:
        """Longest step s the legs span in double support with the waist at each height of
        ``waist_z`` [m]: at the landing (CoM ``bias`` ahead of the rear sole centre) or at the
        take-off of the rear foot (CoM ``bias`` behind the front sole centre), both legs within
        ``reach_ratio`` of their length and every pitch joint within its limits (bisection
        on s for all heights at once; 0 where not even a tiny step works)."""
        waist_z = np.atleast_1d(np.asarray(waist_z, float))
        centre = self.sole_centre_x
        z0 = self.m.ankle_to_sole
        n = len(waist_z)

        def ok(step: np.ndarray) -> np.ndarray:
            front, rear = np.column_stack([step, np.full(n, z0), np.zeros(n)]), \
                np.column_stack([np.zeros(n), np.full(n, z0), np.zeros(n)])
            com_x = step + centre - bias if takeoff else np.full(n, centre + bias)
            stance, swing = (front, rear) if takeoff else (rear, front)
            hip_x, legs, _, good = self._hips_for_com(com_x, waist_z, stance, swing,
                                                      self._lean(takeoff))
            for leg in legs:
                good &= legs_within_limits(self.m, leg)
                good &= np.linalg.norm(leg.ankle - leg.hip, axis=1) <= self.reach
            return good
        lo, hi = np.zeros(n), np.full(n, 2.0 * self.reach)
        possible = ok(np.full(n, 1e-3))
        for _ in range(25):
            mid = 0.5 * (lo + hi)
            good = ok(mid)
            lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
        return np.where(possible, lo, 0.0)

    def _lean(self, phase3: bool) -> float:
        """The upper body's lean in single support on the rear foot (phase 1, the landing)
        or on the front foot (phase 3, the take-off)."""
        return self.config.lean_phase3 if phase3 else self.config.lean_phase1

    def _reach_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Waist heights and the steps they let the legs span at landing and take-off."""
        if self._reach is None:
            heights = np.arange(self.config.min_waist_height_m, 0.66, 0.005)
            bias = self.config.com_bias_m
            self._reach = (heights, self.double_support_reach(heights, bias, False),
                           self.double_support_reach(heights, bias, True))
        return self._reach

    # -- cancel --------------------------------------------------------------------------
    def cancel_plan(self, plan: Plan, k_now: int, task_id: str) -> Plan:
        """The rest of ``plan`` from sample ``k_now`` to the next moment both feet are down;
        if the feet are not side by side there (a straddle over the obstacle), the plan
        goes on for ``cancel_lead_s`` at least (the controller is further on than the
        planner's view of it when the cancel arrives, and a replacing plan must agree with the
        running one there), then plays backwards to the last moment before ``k_now`` at which
        they were
        (a quasi-static plan reversed is as safe as forwards: the same postures and swept
        clearances); then the CoM to the centre of the two soles and a hold: a balanced stance
        reached without a jump in any reference position.

        Raises:
            PlanningError: ``k_now`` outside the plan.
        """
        if not 0 <= k_now < plan.n:
            raise PlanningError(f'sample {k_now} is outside the plan (0..{plan.n - 1})')
        floor = min(plan.left_foot[0, 2], plan.right_foot[0, 2])
        down = ((plan.support == SUPPORT_DOUBLE)
                & (np.abs(plan.left_foot[:, 2] - floor) < 1e-3)
                & (np.abs(plan.right_foot[:, 2] - floor) < 1e-3))
        later = np.nonzero(down[k_now:])[0]
        k_d = k_now + int(later[0]) if len(later) else plan.n - 1
        aligned = down & (np.abs(plan.left_foot[:, 0] - plan.right_foot[:, 0])
                          <= self.config.feet_aligned_tolerance_m)
        if not aligned[k_d]:
            lead = k_now + int(round(self.config.cancel_lead_s / plan.dt))
            later = np.nonzero(down[lead:])[0]
            k_d = lead + int(later[0]) if len(later) else plan.n - 1
        index = list(range(k_now, k_d + 1))
        phases = list(plan.phase[k_now:k_d + 1])
        if not aligned[k_d]:
            before = np.nonzero(aligned[:k_now + 1])[0]
            if len(before):
                back = list(range(k_d - 1, int(before[-1]) - 1, -1))
                index += back
                phases += ['cancel_back'] * len(back)
        k_e = index[-1]
        centre = self._soles_centre(plan.left_foot[k_e, 0], plan.left_foot[k_e, 1],
                                    plan.right_foot[k_e, 0], plan.right_foot[k_e, 1])
        n = max(1, int(round(self.config.closing_s / plan.dt)))
        s = _smooth(np.arange(1, n + 1) / n)[:, None]
        com = plan.com[k_e] + s * np.append(centre - plan.com[k_e, :2], 0.0)
        waist = np.tile(plan.waist[k_e], (n, 1))
        waist[:, :2] += com[:, :2] - plan.com[k_e, :2]
        hold = int(round(self.config.settle_s / plan.dt))
        com = np.vstack([com, np.tile(com[-1], (hold, 1))])
        waist = np.vstack([waist, np.tile(waist[-1], (hold, 1))])
        m = len(com)
        posture = {}
        if plan.posture_joints:
            # back to the posture the plan started from (half-sitting: no lean)
            last = plan.posture[k_e]
            back = last + s * (plan.posture[0] - last)
            posture = {'posture_joints': tuple(plan.posture_joints),
                       'posture': np.vstack([plan.posture[index], back,
                                             np.tile(back[-1], (hold, 1))])}
        out = Plan(task_id=task_id, dt=plan.dt, **posture,
                   com=np.vstack([plan.com[index], com]),
                   waist=np.vstack([plan.waist[index], waist]),
                   left_foot=np.vstack([plan.left_foot[index],
                                        np.tile(plan.left_foot[k_e], (m, 1))]),
                   right_foot=np.vstack([plan.right_foot[index],
                                         np.tile(plan.right_foot[k_e], (m, 1))]),
                   support=np.concatenate([plan.support[index], np.full(m, SUPPORT_DOUBLE)]),
                   phase=phases + ['cancel'] * m)
        out.validate()
        return out

    # -- back to a stance ----------------------------------------------------------------
    def stance_plan(self, start: StartState, obstacle: Obstacle | None, task_id: str,
                    dt: float = CONTROL_PERIOD_S) -> Plan:
        """Feet side by side again from a stance with one foot ahead (where a cancel leaves
        the robot): the CoM over the rear sole's centre, the front foot lifted
        ``stance_lift_m`` and put down beside the rear one (the rear foot's x, its own y and
        heading), the CoM to the centre of the soles, a hold. The foot moves back, away from
        the obstacle.

        Raises:
            PlanningError: the feet are already side by side, or the obstacle lies between
                them (the rear foot would have to step over it).
        """
        cfg = self.config
        lx, rx = float(start.left_sole[0]), float(start.right_sole[0])
        if abs(lx - rx) <= cfg.feet_aligned_tolerance_m:
            raise PlanningError(f'the feet are already side by side ({abs(lx - rx) * 1000:.0f} '
                                f'mm apart in x)')
        front, rear = ('left', 'right') if lx > rx else ('right', 'left')
        soles = {'left': start.left_sole, 'right': start.right_sole}
        f, r = soles[front], soles[rear]
        if obstacle is not None and obstacle.far_x > r[0] - self.m.foot_back and \
                obstacle.near_x < f[0] + self.m.foot_front:
            raise PlanningError(
                f'the obstacle (x {obstacle.near_x:.3f} to {obstacle.far_x:.3f} m) lies between '
                f'the rear foot (ankle x {r[0]:.3f} m) and the front foot (ankle x {f[0]:.3f} '
                f'm): a stance would need a step over it; reset the simulation (/sim/reset)')
        target = f.copy()
        target[0] = r[0]
        over_rear = self._com_target(r[0], r[1], rear, 0.0)
        feet = {front: f.copy(), rear: r.copy()}
        centre = self._soles_centre(*(target[:2] if front == 'left' else r[:2]),
                                    *(r[:2] if front == 'left' else target[:2]))
        segments = [('stance_shift', cfg.closing_s, over_rear, None),
                    ('stance_settle', cfg.settle_s, over_rear, None),
                    ('stance_swing', cfg.stance_swing_s, over_rear, (f, target)),
                    ('stance_centre', cfg.closing_s, centre, None),
                    ('stance_hold', cfg.settle_s, centre, None)]
        com, waist, left, right, support, phase = [start.com], [start.waist], \
            [start.left_sole], [start.right_sole], [SUPPORT_DOUBLE], ['stance_shift']
        for name, seconds, com_to, swing in segments:
            n = max(1, int(round(seconds / dt)))
            c0 = com[-1].copy()
            for i in range(1, n + 1):
                s = float(_smooth(np.array([i / n]))[0])
                c = c0.copy()
                c[:2] = c0[:2] + s * (np.asarray(com_to) - c0[:2])
                w = start.waist.copy()
                w[:2] += c[:2] - start.com[:2]
                if swing is not None:
                    a, b = swing
                    pose = a.copy()
                    pose[:3] = a[:3] + s * (b[:3] - a[:3])
                    pose[2] += cfg.stance_lift_m * math.sin(math.pi * i / n)
                    feet[front] = pose
                com.append(c)
                waist.append(w)
                left.append(feet['left'].copy())
                right.append(feet['right'].copy())
                support.append((SUPPORT_LEFT if rear == 'left' else SUPPORT_RIGHT)
                               if swing is not None else SUPPORT_DOUBLE)
                phase.append(name)
            if swing is not None:
                feet[front] = swing[1].copy()
        out = Plan(task_id=task_id, dt=dt, com=np.array(com), waist=np.array(waist),
                   left_foot=np.array(left), right_foot=np.array(right),
                   support=np.array(support), phase=phase)
        out.validate()
        return out

    # -- the plan ------------------------------------------------------------------------
    def plan(self, obstacle: Obstacle, feasibility: Feasibility, start: StartState,
             task_id: str = 'stepover') -> StepOverPlan:
        """Plan the whole step-over (see module docstring).

        Raises:
            PlanningError: infeasible, out of reach, or below the safety margin; the message
                gives the numbers.
        """
        t0 = time.perf_counter()
        cfg = self.config
        self._check_inputs(obstacle, feasibility, start)
        w, h = obstacle.depth, obstacle.height
        d1, d2 = self.m.foot_front, self.m.foot_back
        s_db = step_length(feasibility.step_length_vo1, feasibility.step_length_vo2)
        waist_x3, waist_z3 = phase1_waist(feasibility.waist_x_vo1, feasibility.waist_x_vo2,
                                          feasibility.waist_z_vo1, feasibility.waist_z_vo2)
        s_min = w + d1 + d2 + cfg.gap_x + cfg.front_heel_gap_m
        s_top = s_db
        if s_top < s_min - 1e-6:
            raise PlanningError(
                f'obstacle {w * 1000:.0f} mm deep needs a step of at least {s_min * 1000:.0f} mm '
                f'(foot {1000 * (d1 + d2):.0f} mm + {cfg.gap_x * 1000:.0f} mm before the box + '
                f'{cfg.front_heel_gap_m * 1000:.0f} mm after it); the database step is '
                f'{s_db * 1000:.0f} mm')
        # the database's step first (eq. 1); if its swept path does not clear, shorter steps
        # (a higher landing waist leaves the swing leg more room to fold over the obstacle)
        candidates = np.arange(max(s_top, s_min), s_min - 1e-6, -cfg.step_length_decrement_m)
        errors = []
        for s_l in candidates:
            s_l = float(s_l)
            straddle = self._choose_straddle(obstacle, s_l, feasibility.max_height_for_depth,
                                             max(waist_z3, cfg.min_waist_height_m))
            if isinstance(straddle, str):
                errors.append(f'step {s_l * 1000:.0f} mm: {straddle}')
                continue
            x_o, waist_z, waist_takeoff = straddle
            for high in cfg.waist_high_offsets_m:
                waist_high = max(waist_z, min(waist_z3 - high, cfg.max_waist_height_m))
                raise_i, gap_i = 0, 0
                while raise_i < len(cfg.waist_raise_tries) and gap_i < cfg.gap_z_tries:
                    raise_m = cfg.waist_raise_tries[raise_i]
                    gap_z = cfg.gap_z + gap_i * cfg.gap_z_step
                    label = (f'step {s_l * 1000:.0f} mm, waist {waist_high * 1000:.0f}/'
                             f'{waist_z * 1000:.0f} mm (+{raise_m * 1000:.0f}), gap '
                             f'{gap_z * 1000:.0f} mm')
                    try:
                        result = self._build(obstacle, start, s_l, x_o, waist_z, gap_z,
                                             raise_m, task_id, waist_high, waist_takeoff)
                    except PlanningError as exc:
                        errors.append(f'{label}: {exc}')
                        break  # unreachable: larger gaps or raises do not help
                    (plan, swings, phases, clearance, where, floor, steps) = result
                    if clearance >= cfg.safety_margin_m - MARGIN_ROUNDING_M:
                        return StepOverPlan(
                            plan=plan, obstacle=obstacle, step_length=s_l,
                            step_length_database=s_db, obstacle_distance=x_o,
                            waist_eq3=(waist_x3, waist_z3), waist_height=waist_high,
                            waist_low=waist_z, waist_takeoff=waist_takeoff,
                            waist_raise=raise_m, gap_z=gap_z,
                            swings=swings, phases=phases, min_clearance=clearance,
                            min_clearance_at=where, min_floor_clearance=floor,
                            approach_steps=steps, attempts=len(errors) + 1,
                            planning_time_s=time.perf_counter() - t0)
                    errors.append(f'{label}: the swept legs come {clearance * 1000:.0f} mm '
                                  f'from the obstacle ({where}); the safety margin is '
                                  f'{cfg.safety_margin_m * 1000:.0f} mm')
                    # vary what can help where the legs came too close: the waist raise for
                    # phase 2, the vertical gap for a swing foot; else the next waist/step
                    if where.startswith('phase2'):
                        raise_i += 1
                    elif any(f'swing {box}' in where for box in ('foot', 'sole', 'ankle')):
                        gap_i += 1
                    else:
                        break
                if raise_i >= len(cfg.waist_raise_tries):
                    break  # phase 2 does not depend on the crossing height: next step length
        raise PlanningError(f'no safe quasi-static step-over for {w * 1000:.0f} x '
                            f'{h * 1000:.0f} mm (steps {s_top * 1000:.0f} to '
                            f'{s_min * 1000:.0f} mm tried); closest attempt: {errors[0]}; '
                            f'last: {errors[-1]}')

    def _check_inputs(self, obstacle: Obstacle, feasibility: Feasibility,
                      start: StartState) -> None:
        cfg = self.config
        values = (obstacle.depth, obstacle.height, obstacle.width, obstacle.x, obstacle.y,
                  obstacle.yaw)
        if not all(math.isfinite(v) for v in values):
            raise PlanningError(f'obstacle has non-finite values {values}')
        if obstacle.depth <= 0 or obstacle.height <= 0 or obstacle.width <= 0:
            raise PlanningError(f'obstacle size must be positive, got depth {obstacle.depth}, '
                                f'height {obstacle.height}, width {obstacle.width} m')
        if not feasibility.feasible:
            raise PlanningError(
                f'infeasible: {obstacle.depth * 1000:.0f} x {obstacle.height * 1000:.0f} mm '
                f'(depth x height); h_max for this depth is '
                f'{feasibility.max_height_for_depth * 1000:.1f} mm, max depth for this height '
                f'{feasibility.max_depth_for_height * 1000:.1f} mm. {feasibility.message}'.strip())
        if abs(obstacle.yaw) > cfg.max_yaw_rad:
            raise PlanningError(f'obstacle yaw {math.degrees(obstacle.yaw):.1f} deg: only '
                                f'obstacles square to the walking direction (within '
                                f'{math.degrees(cfg.max_yaw_rad):.0f} deg) are supported')
        lx, rx = start.left_sole[0], start.right_sole[0]
        if abs(lx - rx) > cfg.feet_aligned_tolerance_m:
            raise PlanningError(f'the feet must start side by side; they are '
                                f'{abs(lx - rx) * 1000:.0f} mm apart in x')
        for name, pose in (('left', start.left_sole), ('right', start.right_sole)):
            yaw = quat_xyzw_yaw(pose[3:])
            if abs(yaw) > cfg.max_yaw_rad:
                raise PlanningError(f'the {name} foot faces {math.degrees(yaw):.1f} deg; the '
                                    f'robot must face +x (the obstacle)')
        centre_y = 0.5 * (start.left_sole[1] + start.right_sole[1])
        if abs(obstacle.y - centre_y) > obstacle.width / 2.0:
            raise PlanningError(f'the obstacle (y = {obstacle.y:.3f} m, width '
                                f'{obstacle.width:.3f} m) is not in the walking path '
                                f'(feet centred at y = {centre_y:.3f} m)')
        distance = obstacle.near_x - max(lx, rx) - self.m.foot_front
        if distance > cfg.max_approach_m:
            raise PlanningError(f'the obstacle is {distance:.2f} m ahead of the toes; the '
                                f'approach is limited to {cfg.max_approach_m:.1f} m')
        if obstacle.far_x < max(lx, rx) - self.m.foot_back:
            raise PlanningError('the obstacle is behind the robot')

    @property
    def nearest_obstacle_distance(self) -> float:
        """The least x_o: the rear toes x' behind the box [m]."""
        return self.m.foot_front + self.config.gap_x

    def _farthest_obstacle_distance(self, obstacle: Obstacle, s_l: float) -> float:
        """The largest x_o of a step s_l: the landed front heel ``front_heel_gap_m`` from
        the far face, as the feasibility database allows [m]."""
        return s_l - obstacle.depth - self.m.foot_back - self.config.front_heel_gap_m

    def eq1_obstacle_distance(self, obstacle: Obstacle, s_l: float, h_max: float) -> float:
        """Eq. (1)'s x_o for a step s_l, kept where the feet fit on both sides [m]."""
        d1, d2, w = self.m.foot_front, self.m.foot_back, obstacle.depth
        return min(max(obstacle_distance(d1, d2, s_l, w, obstacle.height, h_max),
                       self.nearest_obstacle_distance), self._farthest_obstacle_distance(
                           obstacle, s_l))

    def _choose_straddle(self, obstacle: Obstacle, s_l: float, h_max: float,
                         landing_cap: float) -> tuple[float, float, float] | str:
        """x_o and the landing and take-off waist heights of a step s_l.

        Eq. (1)'s x_o first, with x', x'' kept on both sides. Where one of its straddles
        comes too close, every x_o from the even split of the free space (eq. (1) at h = 0)
        to a front heel ``front_heel_gap_m`` from the far face (the database's bound),
        ``obstacle_distance_step_m`` apart; the one whose closer straddle keeps the most
        room. (The shipped database's optimum puts the front heel at its bound, where eq. (1)
        clipped puts it too, so its boxes need no search; an answer whose h_max is higher,
        0.40 m for 50 x 200 mm, has eq. (1) put the rear foot 7 mm nearer the box than a
        straddle allows.)

        Returns:
            (x_o, landing waist, take-off waist), or why none did.
        """
        cfg = self.config
        d1, d2, w = self.m.foot_front, self.m.foot_back, obstacle.depth
        eq1 = self.eq1_obstacle_distance(obstacle, s_l, h_max)

        def straddles(x_o: np.ndarray):
            waist_z, land_clear = self._straddle_waists(obstacle, s_l, x_o, False, landing_cap)
            waist_takeoff, take_clear = self._straddle_waists(obstacle, s_l, x_o, True,
                                                              cfg.max_waist_height_m)
            return waist_z, waist_takeoff, land_clear, take_clear
        waist_z, waist_takeoff, land_clear, take_clear = (
            float(v[0]) for v in straddles(np.array([eq1])))
        if not (math.isnan(waist_z) or math.isnan(waist_takeoff)):
            return eq1, waist_z, waist_takeoff
        which, best = (('landing', land_clear) if math.isnan(waist_z) else
                       ('take-off', take_clear))
        why = (f'at the {which} (both feet flat, x_o {eq1 * 1000:.0f} mm of eq. (1)) '
               + (f'the legs come at best {best * 1000:.0f} mm from the obstacle; the safety '
                  f'margin is {cfg.safety_margin_m * 1000:.0f} mm' if best > -math.inf
                  else 'no waist height spans the step with the CoM held'))
        even = max(d1 + 0.5 * (s_l - w - d1 - d2), self.nearest_obstacle_distance)
        top = self._farthest_obstacle_distance(obstacle, s_l)
        found, room = None, cfg.safety_margin_m - MARGIN_ROUNDING_M   # as _straddle_waists
        grid = np.arange(even, top + 1e-9, cfg.obstacle_distance_step_m)
        for x_o, *straddle in zip(grid, *straddles(grid)):
            waist_z, waist_takeoff, land_clear, take_clear = (float(v) for v in straddle)
            if not (math.isnan(waist_z) or math.isnan(waist_takeoff)) and \
                    min(land_clear, take_clear) >= room:
                found, room = (float(x_o), waist_z, waist_takeoff), min(land_clear, take_clear)
        if found is None:
            return why + (f'; no x_o from {even * 1000:.0f} to {top * 1000:.0f} mm keeps it '
                          'at both' if top >= even else '')
        return found

    def _straddle_postures(self, s_l: float, takeoff: bool, cap: float) -> tuple | None:
        """The landing (or take-off) postures of a step s_l that :meth:`_straddle_waists`
        chooses from, the rear ankle at x = 0: (waist heights, highest first; the leg
        outlines, (n, links, 4, 2); whether each holds the CoM), or None when no waist
        height spans the step. Memoised: a refused step asks for them again over the x_o
        grid, and they depend on nothing else."""
        key = (s_l, takeoff, cap)
        if key in self._postures:
            return self._postures[key]
        cfg = self.config
        heights, land, take = self._reach_table()
        reach = take if takeoff else land
        ok = (reach >= s_l + cfg.reach_reserve_m - 1e-9) & (heights <= cap + 1e-9)
        postures = None
        if ok.any():
            z = heights[ok][::-1]
            n = len(z)
            z0 = self.m.ankle_to_sole
            centre = self.sole_centre_x
            com_x = np.full(n, s_l + centre - cfg.com_bias_m if takeoff
                            else centre + cfg.com_bias_m)
            rear = np.tile([0.0, z0, 0.0], (n, 1))
            front = np.tile([s_l, z0, 0.0], (n, 1))
            _, legs, _, held = self._hips_for_com(com_x, z, front if takeoff else rear,
                                                  rear if takeoff else front,
                                                  self._lean(takeoff))
            postures = (z, np.concatenate([legs_polygons(self.m, leg, self.LINKS)
                                           for leg in legs], axis=1), held)
        if len(self._postures) >= 64:
            self._postures.clear()
        self._postures[key] = postures
        return postures

    def _straddle_waists(self, obstacle: Obstacle, s_l: float, x_o: np.ndarray,
                         takeoff: bool, cap: float) -> tuple[np.ndarray, np.ndarray]:
        """The waist height for the landing (or the take-off) of a step s_l with the rear
        ankle x_o before the obstacle, for each x_o: the highest, not above ``cap``, whose
        legs span s_l (plus the reserve) with the CoM where the planner holds it and keep
        the safety margin from the obstacle (both feet flat around the box). These postures
        do not depend on the crossing height, the waist raise or the gaps, so a step that
        fails here is skipped without building whole plans; nor on x_o, which only moves
        them along the floor (:meth:`_straddle_postures`, solved once and shifted).

        Returns:
            (heights, clearances), (len(x_o),) each; NaN height where none keeps the margin
            (the clearance is then the best one found, -inf when none can hold the CoM).
        """
        cfg = self.config
        x_o = np.asarray(x_o, float)
        postures = self._straddle_postures(s_l, takeoff, cap)
        if postures is None:
            return np.full(len(x_o), math.nan), np.full(len(x_o), -math.inf)
        z, polys, held = postures
        n = len(z)
        shift = np.zeros((len(x_o), 1, 1, 1, 2))
        shift[:, 0, 0, 0, 0] = obstacle.near_x - x_o
        d = polygon_separation_batch((polys[None] + shift).reshape(-1, 4, 2),
                                     np.array(obstacle.outline()))
        clearance = np.where(held, d.reshape(len(x_o), n, -1).min(axis=2), -np.inf)  # (k, n)
        good = clearance >= cfg.safety_margin_m - MARGIN_ROUNDING_M
        first = np.argmax(good, axis=1)
        any_good = good.any(axis=1)
        rows = np.arange(len(x_o))
        return (np.where(any_good, z[first], math.nan),
                np.where(any_good, clearance[rows, first], clearance.max(axis=1)))

    def _reachable_waist(self, com_x: np.ndarray, waist_z: np.ndarray, stance: np.ndarray,
                         swing: np.ndarray, lean: np.ndarray) -> np.ndarray:
        """The highest waist, not above ``waist_z``, from which both legs reach their ankles
        within ``reach_ratio`` with the CoM on ``com_x``, per sample (bisection; where even
        the deepest squat does not reach, that squat, and the plan's reach check then
        refuses). A swing path arches and overshoots about its control points; this keeps
        the waist low enough there instead of stretching the leg."""
        lo = np.full(len(waist_z), self.config.min_waist_height_m)
        hi = np.asarray(waist_z, float).copy()

        def reached(z):
            _, legs, _, ok = self._hips_for_com(com_x, z, stance, swing, lean)
            for leg in legs:
                ok &= np.linalg.norm(leg.ankle - leg.hip, axis=1) <= self.reach - 1e-4
            return ok
        top = reached(hi)
        if top.all():
            return hi
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            good = reached(mid)
            lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
        return np.where(top, waist_z, lo)

    def _sole_extents(self) -> np.ndarray:
        """(len(sole_angles), 3): :func:`foot_extent` at each of the config's sole angles."""
        if self._extents is None:
            self._extents = np.array([foot_extent(self.m, a) for a in self.config.sole_angles])
        return self._extents

    def _control_points(self, obstacle: Obstacle, x_start: float, s_l: float, gap_z: float,
                        hip_x: float, waist_z: float, stance: tuple, com_x: float,
                        foot: str, lean: float) -> np.ndarray:
        """f1..f4 (ankle x, z, α) of one swing: gaps around the obstacle, α by leg IK."""
        cfg = self.config
        outline = obstacle.outline()
        z0 = self.m.ankle_to_sole
        points = [(x_start, z0, 0.0)]
        alphas = np.array(cfg.sole_angles, float)
        extent = self._sole_extents()   # xmin, xmax, zmin per sole angle
        outline = np.array(outline)
        m = len(alphas)
        for where in ('before', 'after'):
            ax = (obstacle.near_x - cfg.gap_x - extent[:, 1] if where == 'before' else
                  obstacle.far_x + cfg.gap_x - extent[:, 0])
            az = obstacle.height + gap_z - extent[:, 2]
            _, (a, b), _, ok = self._hips_for_com(
                np.full(m, com_x), np.full(m, waist_z), np.tile(stance, (m, 1)),
                np.column_stack([ax, az, alphas]), lean)
            ok &= legs_within_limits(self.m, a) & legs_within_limits(self.m, b)
            ok &= np.linalg.norm(a.ankle - a.hip, axis=1) <= self.reach
            ok &= np.linalg.norm(b.ankle - b.hip, axis=1) <= self.reach - cfg.control_reserve_m
            if not ok.any():
                raise PlanningError(
                    f'{foot} foot: no sole angle in [{alphas.min():.2f}, {alphas.max():.2f}] '
                    f'rad lets the leg reach control point f{2 if where == "before" else 3} '
                    f'({gap_z * 1000:.0f} mm above the {obstacle.height * 1000:.0f} mm obstacle) '
                    f'within the joint limits from a waist {waist_z * 1000:.0f} mm high')
            polys = legs_polygons(self.m, b, LEG_KNEE_BOXES)
            clearance = polygon_separation_batch(polys.reshape(-1, 4, 2), outline).reshape(
                m, len(LEG_KNEE_BOXES)).min(axis=1)
            margin = self._limit_margin(b)
            # prefer room to the joint limits (the path between the points needs it), then
            # leg clearance, then a flatter sole
            score = np.minimum(clearance, 0.08) + np.minimum(margin, 0.15) - 0.02 * np.abs(alphas)
            i = int(np.argmax(np.where(ok, score, -np.inf)))
            points.append((float(ax[i]), float(az[i]), float(alphas[i])))
        points.append((x_start + s_l, z0, 0.0))
        return np.array(points)

    def _swing(self, foot: str, phase: str, points: np.ndarray, duration: float,
               t_start: float, legs: tuple | None = None) -> SwingPath:
        """Eq. (2) paths for x, z and α through f1..f4.

        The times t2, t3 of the interior points are not given by the paper; with C2
        continuity they decide how far the path arches above f2, f3 (and backs up in x). They
        are chosen on a grid to minimise the overshoot: z above the higher interior point plus
        x outside [f1, f4], plus three times any dip below the lower interior point; among
        the times whose foot stays below ``max_swing_speed_m_s`` and, when ``legs`` (CoM x,
        crossing waist height, stance ankle and lean of the phase) is given, whose swing leg
        stays within its joint limits and reach from f2 to f3 (the arch between them lifts
        the thigh further than the control points do), if any. When the leg follows only
        paths too fast for ``duration``, the least-overshoot one of them is taken and the
        swing lengthened until it is slow enough (the path's shape does not depend on its
        duration, its speed does): near h_max the one path low enough for the thigh arches
        least because it is fast (50 x 205 mm: 1 of the 49 candidates, at 4 s too fast).
        The returned path's ``times[-1]`` is its duration.
        """
        z_top, z_low = points[1:3, 1].max(), points[1:3, 1].min()
        x_lo, x_hi = sorted((points[0, 0], points[3, 0]))
        candidates = _path_matrices(float(duration))
        paths = np.stack([E @ points for _, E, _ in candidates])      # (C, 81, 3)
        step = float(duration) / (paths.shape[1] - 1)
        speed = np.linalg.norm(np.diff(paths[:, :, :2], axis=1), axis=2).max(axis=1) / step
        costs = []
        for (_, _, middle), path in zip(candidates, paths):
            x, z = path[:, 0], path[:, 1]
            costs.append(max(0.0, z.max() - z_top) + max(0.0, x_lo - x.min())
                         + max(0.0, x.max() - x_hi)
                         + 3.0 * max(0.0, z_low - (z[middle].min() if middle.any() else z_low)))
        order = np.argsort(costs, kind='stable')
        # the least overshoot whose foot and leg can follow it, else the least overshoot the
        # leg follows (slowed), else the least overshoot: the leg checked on the first alone
        # (it usually fits), then on the rest in a batch
        v_max = self.config.max_swing_speed_m_s
        fast_enough = [int(i) for i in order if speed[i] <= v_max]
        chosen = fast_enough[0] if fast_enough else int(order[0])
        slowed = float(duration)
        if legs is not None:
            def between(i):
                return paths[i][candidates[i][2]]
            if not (fast_enough and self._leg_follows([between(chosen)], legs)[0]):
                rest = [int(i) for i in order if i != chosen]
                fitting = [i for i, ok in zip(rest, self._leg_follows(
                    [between(i) for i in rest], legs)) if ok]
                fast = [i for i in fitting if speed[i] <= v_max]
                chosen = fast[0] if fast else (fitting[0] if fitting else int(order[0]))
                if fitting and not fast:   # the same shape, slow enough (0.1 s steps)
                    slowed = math.ceil(float(duration) * speed[chosen] / v_max / 0.1) * 0.1
        times = candidates[chosen][0] * (slowed / float(duration))
        return SwingPath(foot, phase, times, points, *(solve_434(times, points[:, i])
                                                       for i in range(3)), t_start=t_start)

    def _leg_follows(self, paths: list[np.ndarray], legs: tuple) -> list[bool]:
        """For each path of (ankle x, z, α) samples: whether the swing leg reaches every
        sample within its joint limits and reach, given (CoM x, waist height, stance ankle,
        lean); all paths in one batch."""
        com_x, waist_z, stance, lean = legs
        if not paths:
            return []
        samples = np.concatenate(paths)
        k = len(samples)
        _, (_, leg), _, ok = self._hips_for_com(np.full(k, com_x), np.full(k, waist_z),
                                                np.tile(stance, (k, 1)), samples, lean)
        ok &= legs_within_limits(self.m, leg)
        ok &= np.linalg.norm(leg.ankle - leg.hip, axis=1) <= self.reach + 1e-6
        ends = np.cumsum([len(p) for p in paths])
        return [bool(part.all()) for part in np.split(ok, ends[:-1])]

    def _build(self, obstacle: Obstacle, start: StartState, s_l: float, x_o: float,
               waist_z: float, gap_z: float, raise_m: float, task_id: str,
               waist_high: float, waist_takeoff: float):
        cfg = self.config
        dt = cfg.dt
        z0 = self.m.ankle_to_sole
        ly, ry = float(start.left_sole[1]), float(start.right_sole[1])
        lx, rx = float(start.left_sole[0]), float(start.right_sole[0])
        # sole z of the floor and the standing waist (the plan starts where the robot is)
        floor_z = 0.5 * (start.left_sole[2] + start.right_sole[2])
        stand_waist_z = float(start.waist[2]) - floor_z
        target_x = obstacle.near_x - x_o  # both ankles here before phase 1
        segments: list[_Segment] = []
        ankles = {'left': np.array([lx, z0, 0.0]), 'right': np.array([rx, z0, 0.0])}
        com_xy = np.array(start.com[:2], float)
        waist = stand_waist_z
        lean = 0.0

        def add(name, n, support, com_to=None, waist_to=None, swing=None, com_path=None,
                waist_path=None, lean_to=None):
            nonlocal com_xy, waist, lean
            tau = np.arange(1, n + 1) / n
            s = _smooth(tau)[:, None]
            c = com_path(tau) if com_path is not None else (
                com_xy + s * ((com_to if com_to is not None else com_xy) - com_xy))
            wz = waist_path(tau) if waist_path is not None else (
                waist + s[:, 0] * ((waist_to if waist_to is not None else waist) - waist))
            le = lean + s[:, 0] * ((lean_to if lean_to is not None else lean) - lean)
            feet = {k: np.tile(v, (n, 1)) for k, v in ankles.items()}
            if swing is not None:
                foot, path = swing
                feet[foot] = path(tau)
                ankles[foot] = feet[foot][-1].copy()
                other = 'right' if foot == 'left' else 'left'
                wz = np.minimum(wz, self._reachable_waist(c[:, 0], wz, feet[other], feet[foot],
                                                          le))
            segments.append(_Segment(name, np.full(n, support), c, wz, feet, le))
            com_xy, waist, lean = c[-1].copy(), float(wz[-1]), float(le[-1])

        def samples(seconds):
            return max(1, int(round(seconds / dt)))

        def low_step(foot, dx):
            a = ankles[foot].copy()

            def path(tau):
                out = np.tile(a, (len(tau), 1))
                out[:, 0] += dx * _smooth(tau)
                out[:, 1] += cfg.approach_lift_m * np.sin(np.pi * tau) ** 2
                return out
            return foot, path

        # 1. approach: feet-together steps
        distance = target_x - max(lx, rx)
        steps = int(math.ceil(abs(distance) / cfg.approach_step_m - 1e-9))
        first_x = {'left': lx, 'right': rx}
        for i in range(steps):
            for foot, other in (('left', 'right'), ('right', 'left')):
                goal = target_x if i == steps - 1 else first_x[foot] + distance * (i + 1) / steps
                dx = goal - ankles[foot][0]
                oy = ry if other == 'right' else ly
                add('approach', samples(cfg.shift_s), SUPPORT_DOUBLE,
                    com_to=self._com_target(ankles[other][0], oy, other, 0.0))
                add('approach', samples(cfg.approach_swing_s),
                    SUPPORT_RIGHT if foot == 'left' else SUPPORT_LEFT, swing=low_step(foot, dx))
            add('approach', samples(cfg.shift_s), SUPPORT_DOUBLE,
                com_to=self._soles_centre(ankles['left'][0], ly, ankles['right'][0], ry))
        # 2. prepare: CoM over the rear (right) foot, waist down
        x_r = ankles['right'][0]
        com_p1 = self._com_target(x_r, ry, 'right', cfg.com_bias_m)
        add('prepare', samples(cfg.prepare_s), SUPPORT_DOUBLE, com_to=com_p1,
            waist_to=waist_high, lean_to=cfg.lean_phase1)
        add('prepare', samples(cfg.settle_s), SUPPORT_DOUBLE)  # let the measured CoM arrive
        # 3. phase 1: left foot over
        hip_guess = com_p1[0] - 0.02
        stance_r = (x_r, z0, 0.0)
        pts1 = self._control_points(obstacle, ankles['left'][0], s_l, gap_z, hip_guess,
                                    waist_high, stance_r, com_p1[0], 'left', cfg.lean_phase1)
        t_phase1 = sum(len(s.support) for s in segments) * dt
        swing1 = self._swing('left', 'phase1_front_foot', pts1, cfg.swing_s, t_phase1,
                             (com_p1[0], waist_high, stance_r, cfg.lean_phase1))
        T1 = float(swing1.times[-1])   # cfg.swing_s, or longer where the path must be slower
        # the waist stays high while the foot crosses and lowers after f3 as the foot
        # comes down for the landing
        add('phase1_front_foot', samples(T1), SUPPORT_RIGHT,
            swing=('left', lambda tau: swing1.sample(tau * T1)),
            waist_path=lambda tau: waist_high + (waist_z - waist_high) * _descent(
                swing1, tau * T1, z0, after_f3=True))
        # 4. phase 2: CoM to the front foot through the middle point, waist raised there
        x_f = ankles['left'][0]
        com_p3 = self._com_target(x_f, ly, 'left', -cfg.com_bias_m)
        mid = np.array([0.5 * (com_p1[0] + com_p3[0]), 0.5 * (ly + ry)])
        add('phase2_transfer', samples(cfg.settle_s), SUPPORT_DOUBLE)  # touch-down settles
        T2 = cfg.transfer_s
        times = (0.0, T2 / 2, T2)
        cx = solve_piecewise(times, (com_p1[0], mid[0], com_p3[0]), (4, 4))
        cy = solve_piecewise(times, (com_p1[1], mid[1], com_p3[1]), (4, 4))
        wz = solve_piecewise(times, (waist_z, max(waist_z, waist_takeoff) + raise_m,
                                     waist_takeoff), (4, 4))
        add('phase2_transfer', samples(T2), SUPPORT_DOUBLE,
            com_path=lambda tau: np.stack([cx.evaluate(tau * T2), cy.evaluate(tau * T2)],
                                          axis=1),
            waist_path=lambda tau: wz.evaluate(tau * T2), lean_to=cfg.lean_phase3)
        add('phase2_transfer', samples(cfg.settle_s), SUPPORT_DOUBLE)
        # 5. phase 3: right foot over, landing beside the left one
        t_phase3 = sum(len(s.support) for s in segments) * dt
        pts3 = self._control_points(obstacle, ankles['right'][0], s_l, gap_z, com_p3[0] + 0.02,
                                    waist_high, (x_f, z0, 0.0), com_p3[0], 'right',
                                    cfg.lean_phase3)
        swing3 = self._swing('right', 'phase3_rear_foot', pts3, cfg.swing_s, t_phase3,
                             (com_p3[0], waist_high, (x_f, z0, 0.0), cfg.lean_phase3))
        T3 = float(swing3.times[-1])
        # the waist rises from the low (reaching) height as the foot rises to f2
        add('phase3_rear_foot', samples(T3), SUPPORT_LEFT,
            swing=('right', lambda tau: swing3.sample(tau * T3)),
            waist_path=lambda tau: waist_takeoff + (waist_high - waist_takeoff) * (
                1.0 - _descent(swing3, tau * T3, z0, after_f3=False)))
        # 6. closing: CoM between the feet, waist back up
        centre = self._soles_centre(ankles['left'][0], ly, ankles['right'][0], ry)
        add('closing', samples(cfg.closing_s), SUPPORT_DOUBLE, com_to=centre,
            waist_to=stand_waist_z, lean_to=0.0)
        return self._assemble(segments, obstacle, start, floor_z, (ly, ry), [swing1, swing3],
                              task_id, steps)

    def _assemble(self, segments, obstacle, start, floor_z, feet_y, swings, task_id, steps):
        """Waist x and CoM z from the quasi-static model, clearance check, the Plan."""
        cfg = self.config
        dt = cfg.dt
        support = np.concatenate([s.support for s in segments])
        com_xy = np.concatenate([s.com_xy for s in segments])
        waist_z = np.concatenate([s.waist_z for s in segments])
        lean = np.concatenate([[0.0]] + [s.lean for s in segments])
        feet = {k: np.concatenate([s.ankles[k] for s in segments]) for k in ('left', 'right')}
        names = [s.name for s in segments for _ in range(len(s.support))]
        n = len(support) + 1
        # sample 0: where the robot is
        support = np.concatenate([[SUPPORT_DOUBLE], support])
        com_xy = np.vstack([start.com[:2], com_xy])
        waist_z = np.concatenate([[float(start.waist[2]) - floor_z], waist_z])
        for k in feet:
            first = np.array([start.left_sole[0] if k == 'left' else start.right_sole[0],
                              self.m.ankle_to_sole, 0.0])
            feet[k] = np.vstack([first, feet[k]])
        names = [names[0]] + names
        # coarse samples: hip x from the CoM references, CoM z, clearance
        # every check_period_s where the legs pass the obstacle, 2.5 times sparser elsewhere
        stride = max(1, int(round(cfg.check_period_s / dt)))
        crossing = np.concatenate([[segments[0].name.startswith('phase')]] + [
            np.full(len(s.support), s.name.startswith('phase')) for s in segments])
        fine = np.arange(0, n, stride)
        sparse_ = np.arange(0, n, int(2.5 * stride))
        coarse = np.unique(np.concatenate([fine[crossing[fine]], sparse_[~crossing[sparse_]],
                                           [0, n - 1]]))
        outline = np.array(obstacle.outline())
        right = (support[coarse] == SUPPORT_RIGHT)[:, None]
        stance = np.where(right, feet['right'][coarse], feet['left'][coarse])
        swing = np.where(right, feet['left'][coarse], feet['right'][coarse])
        hip_x, legs, com_z, ok = self._hips_for_com(com_xy[coarse, 0], waist_z[coarse], stance,
                                                    swing, lean[coarse])
        if not ok.all():
            i = int(np.argmin(ok))
            k = coarse[i]
            raise PlanningError(
                f'at {k * dt:.2f} s ({names[k]}) no waist position puts the CoM on its '
                f'reference with both legs in reach (waist {waist_z[k] * 1000:.0f} mm high, '
                f'CoM x {com_xy[k, 0]:.3f} m, ankles at x {stance[i, 0]:.3f} and '
                f'{swing[i, 0]:.3f} m, {stance[i, 1] * 1000:.0f} and {swing[i, 1] * 1000:.0f} '
                f'mm high)')
        for leg, label in zip(legs, ('stance', 'swing')):
            side = np.where(right[:, 0], *(('right', 'left') if label == 'stance'
                                           else ('left', 'right')))
            limits = legs_within_limits(self.m, leg)
            if not limits.all():
                i = int(np.argmin(limits))
                raise PlanningError(
                    f'at {coarse[i] * dt:.2f} s ({names[coarse[i]]}) the {side[i]} leg needs '
                    f'joint angles outside the limits (hip {leg.hip_pitch[i]:.2f}, knee '
                    f'{leg.knee[i]:.2f}, ankle {leg.ankle_pitch[i]:.2f} rad)')
            length = np.linalg.norm(leg.ankle - leg.hip, axis=1)
            stretched = length > self.reach + 1e-6
            if stretched.any():
                i = int(np.argmax(stretched))
                raise PlanningError(
                    f'at {coarse[i] * dt:.2f} s ({names[coarse[i]]}) the {side[i]} leg would '
                    f'be stretched beyond {cfg.reach_ratio:.0%} of its length (hip to ankle '
                    f'{length[i] * 1000:.0f} mm, waist {leg.hip[i, 1] * 1000:.0f} mm high, '
                    f'ankle at x {leg.ankle[i, 0]:.3f} m, {leg.ankle[i, 1] * 1000:.0f} mm high)')
        # clearance of both legs and the swing sole above the floor where the legs cross
        check = crossing[coarse]
        clearance, where, floor = math.inf, '', math.inf
        if check.any():
            polys = np.stack([legs_polygons(self.m, _take(leg, check), self.LINKS)
                              for leg in legs], axis=1)            # (M, 2, links, 4, 2)
            clearance, flat = polygon_min_separation(polys.reshape(-1, 4, 2), outline)
            i, j, link = np.unravel_index(flat, polys.shape[:3])
            where = f'{names[coarse[check][i]]} {("stance", "swing")[j]} {self.LINKS[link]}'
            swing_leg = _take(legs[1], check)
            lifted = swing[check][:, 1] > self.m.ankle_to_sole + 0.005
            if lifted.any():
                a = swing_leg.foot_angle[lifted]
                for px in (-self.m.foot_back, self.m.foot_front):
                    z = swing_leg.ankle[lifted, 1] - px * np.sin(a) - \
                        self.m.ankle_to_sole * np.cos(a)
                    floor = min(floor, float(z.min()))
        t = np.arange(n)
        hip_x_all = np.interp(t, coarse, hip_x)
        com_z_all = np.interp(t, coarse, com_z)
        # the plan starts at the measured CoM: carry the model's offset through
        # coarse[0] is sample 0, where the robot stands
        dx0 = float(start.waist[0]) - hip_x[0]
        dz0 = float(start.com[2]) - (com_z[0] + floor_z)
        com = np.column_stack([com_xy, com_z_all + floor_z + dz0])
        waist = np.zeros((n, 7))
        waist[:, 0] = hip_x_all + dx0
        waist[:, 1] = com_xy[:, 1] - (start.com[1] - start.waist[1])
        waist[:, 2] = waist_z + floor_z
        waist[:, 3:] = start.waist[3:] / np.linalg.norm(start.waist[3:])
        poses = {}
        for k, y in zip(('left', 'right'), feet_y):
            a = feet[k]
            # sole frame = ankle + R(α) (0, 0, -ankle_to_sole)
            pose = np.zeros((n, 7))
            pose[:, 0] = a[:, 0] - np.sin(a[:, 2]) * self.m.ankle_to_sole
            pose[:, 1] = y
            pose[:, 2] = a[:, 1] - np.cos(a[:, 2]) * self.m.ankle_to_sole + floor_z
            pose[:, 3:] = _quat_pitch(a[:, 2])
            poses[k] = pose
        # sample 0 exactly where the robot is
        poses['left'][0], poses['right'][0] = start.left_sole, start.right_sole
        plan = Plan(task_id=task_id, dt=dt, com=com, waist=waist, left_foot=poses['left'],
                    right_foot=poses['right'], support=support.astype(int), phase=names,
                    **_posture(lean))
        plan.validate()
        phases, t0 = [], 0.0
        for s in segments:
            t1 = t0 + len(s.support) * dt
            if phases and phases[-1][0] == s.name:
                phases[-1] = (s.name, phases[-1][1], t1)
            else:
                phases.append((s.name, t0, t1))
            t0 = t1
        return plan, swings, phases, clearance, where, floor, steps
