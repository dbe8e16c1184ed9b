"""The pivot task (paper §IV) as whole-body plans, ROS-free.

From the box (size and pose, measured), where the robot stands and the request's
parameters, :class:`PivotPlanner` builds the task as pieces of :class:`hrp2_tasks.plan.Plan`
that follow each other (each starts with a ``hold`` equal to the previous piece's last
sample, so it can replace that piece wherever it is in its final hold):

1. :meth:`PivotPlanner.begin` — ``stance`` (each foot moves inward: the steps later need less
   sideways CoM motion under the hands), ``reach``/``approach`` (palms to a standoff outside
   the side faces at the grasp height, then onto them), ``squeeze`` (impedance control of
   the grip force, eq. 4, on from here on while the box is held), ``hold``;
2. :meth:`PivotPlanner.sequence`, once per sequence, on the box as measured —
   ``recentre`` (the body back over the feet), ``incline``, ``rotate``, ``lower``
   (:mod:`pivot_manager.pivot_geometry`, palms carried rigidly with the box) and ``settle``;
   then the robot motion phase ``step`` when the box has moved more than D forward since
   the robot last stepped and another sequence follows (CoM forward, onto the right foot, left foot forward, onto the
   left foot, right foot beside it; both hands kept on the box, the grip regulated);
   ``hold``;
3. :meth:`PivotPlanner.finish` — ``release`` (grip set point down, palms off the faces) and
   ``retract`` (arms back, CoM centred): a balanced stance.

:meth:`PivotPlanner.plan` chains all pieces open loop (predicted box): what a dry run reports.
While the box is held the CoM reference follows the palms (the arms alone cannot reach far
enough sideways); the controller shifts it so that the static balancing point (Harada) sits
where the plan puts the CoM while the hands pull.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pinocchio as pin

from hrp2_description.robot_model import robot_geometry
from hrp2_description.world_constants import CONTROL_PERIOD_S
from hrp2_tasks.plan import SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT, Plan, concatenate
from hrp2_tasks.plan_builder import grasp_poses, smoothstep
from hrp2_tasks.start_state import StartState
from pivot_manager.pivot_geometry import Box, PivotSequence, displacement, tip_over_angle, \
    yaw_of

DEG = math.pi / 180.0
# paper §V-B: box 350 x 200 x 1200 mm, 3 kg; two sequences, phi -15 then +15 deg; axis at
# 18.4 deg to the side edge; inclination 5 deg; D = 50 mm; grasp at 620 mm; eq. (4) with
# m = 10 kg, c = 300 N s/m, f_xd = 25 N
PAPER_SEQUENCES = 2
PAPER_ROTATION = 15.0 * DEG
PAPER_INCLINATION = 5.0 * DEG
PAPER_AXIS_ANGLE = 18.4 * DEG
PAPER_STEP_TRIGGER = 0.05
PAPER_GRASP_HEIGHT = 0.62
PAPER_GRASP_FORCE = 25.0
PAPER_IMPEDANCE_MASS = 10.0
PAPER_IMPEDANCE_DAMPING = 300.0

# valid ranges (checked by PivotParameters.validate)
MAX_ROTATION = 45.0 * DEG
MAX_SEQUENCES = 12
GRASP_HEIGHT_RANGE = (0.45, 0.80)    # [m] where both palms reach the faces (arm IK)
GRASP_FORCE_RANGE = (5.0, 60.0)      # [N]
AXIS_ANGLE_RANGE = (1.0 * DEG, 89.0 * DEG)
TIP_MARGIN = 0.5                     # inclination at most this fraction of the tip-over angle
MAX_INCLINATION = 10.0 * DEG         # arm reach while inclined
STEP_TRIGGER_RANGE = (0.01, 0.15)    # [m]
# where the box must be for the arms (box centre relative to the feet centre)
BOX_AHEAD_RANGE = (0.25, 0.50)       # [m] along the robot's heading
BOX_LATERAL_MAX = 0.10               # [m]
BOX_YAW_MAX = 30.0 * DEG
MAX_STEP = 0.15                      # [m] longest step of the robot motion phase
RECENTRE_TOLERANCE = 0.005           # [m] a CoM this close to the feet centre stays put


class PivotError(ValueError):
    """The pivot cannot be planned as requested; the message gives the valid range."""


def _shown(value: float, decimals: int) -> str:
    """A requested value in an error message: fixed decimals, or 3 significant digits when it
    is huge (a fuzzed 1e300 printed in full took a screen)."""
    return f'{value:.{decimals}f}' if abs(value) < 1e6 else f'{value:.3g}'


@dataclasses.dataclass(frozen=True)
class PivotParameters:
    """The request, SI units; zeros in a request mean the paper's values."""

    sequences: int = PAPER_SEQUENCES
    rotation: float = PAPER_ROTATION             # |φ| [rad]
    inclination: float = PAPER_INCLINATION       # θ [rad]
    axis_angle: float = PAPER_AXIS_ANGLE         # [rad]
    step_trigger: float = PAPER_STEP_TRIGGER     # D [m]
    grasp_height: float = PAPER_GRASP_HEIGHT     # [m] above the floor
    grasp_force: float = PAPER_GRASP_FORCE       # f_xd [N]

    @classmethod
    def from_request(cls, sequences: int, rotation: float, inclination: float,
                     axis_angle: float, step_trigger: float, grasp_height: float,
                     grasp_force: float) -> 'PivotParameters':
        """Parameters with zeros replaced by the paper's values (not yet validated)."""
        d = cls()
        return cls(int(sequences) or d.sequences, rotation or d.rotation,
                   inclination or d.inclination, axis_angle or d.axis_angle,
                   step_trigger or d.step_trigger, grasp_height or d.grasp_height,
                   grasp_force or d.grasp_force)

    def validate(self, box: Box) -> None:
        """Check every value against its valid range for this box.

        Raises:
            PivotError: naming the value and its valid range.
        """
        for name in ('rotation', 'inclination', 'axis_angle', 'step_trigger', 'grasp_height',
                     'grasp_force'):
            if not math.isfinite(getattr(self, name)):
                raise PivotError(f'{name} is {getattr(self, name)}; it must be a finite number')
        if not 1 <= self.sequences <= MAX_SEQUENCES:
            raise PivotError(f'sequences = {self.sequences}; valid: 1..{MAX_SEQUENCES}')
        if not 0.0 < self.rotation <= MAX_ROTATION:
            raise PivotError(f'rotation angle {_shown(self.rotation / DEG, 1)} deg; valid: '
                             f'(0, {MAX_ROTATION / DEG:.0f}] deg (a magnitude: the sign alternates '
                             f'by itself, -phi at the right vertex, +phi at the left)')
        lo, hi = AXIS_ANGLE_RANGE
        if not lo <= self.axis_angle <= hi:
            raise PivotError(f'axis angle {_shown(self.axis_angle / DEG, 1)} deg; valid: '
                             f'{lo / DEG:.0f}..{hi / DEG:.0f} deg (the axis must touch the '
                             f'bottom face only at the vertex)')
        tip = min(tip_over_angle(box, side, self.axis_angle) for side in ('right', 'left'))
        limit = min(MAX_INCLINATION, TIP_MARGIN * tip)
        if not 0.0 < self.inclination <= limit:
            raise PivotError(f'inclination {_shown(self.inclination / DEG, 1)} deg; valid: '
                             f'(0, {limit / DEG:.1f}] deg for this box (it tips over its vertex at '
                             f'{tip / DEG:.1f} deg; the arms reach {MAX_INCLINATION / DEG:.0f} '
                             f'deg)')
        lo, hi = STEP_TRIGGER_RANGE
        if not lo <= self.step_trigger <= hi:
            raise PivotError(f'step trigger distance D = '
                             f'{_shown(self.step_trigger * 1000, 0)} mm; valid: '
                             f'{lo * 1000:.0f}..{hi * 1000:.0f} mm')
        lo, hi = GRASP_HEIGHT_RANGE
        top = box.centre[2] + box.height / 2.0 - 0.06
        if not lo <= self.grasp_height <= min(hi, top):
            raise PivotError(f'grasp height {_shown(self.grasp_height, 3)} m; valid: {lo:.2f}..'
                             f'{min(hi, top):.2f} m (arm reach and the box top)')
        lo, hi = GRASP_FORCE_RANGE
        if not lo <= self.grasp_force <= hi:
            raise PivotError(f'grasp force {_shown(self.grasp_force, 1)} N; valid: '
                             f'{lo:.0f}..{hi:.0f} N')


@dataclasses.dataclass(frozen=True)
class PivotTiming:
    """Durations of the plan's segments [s] and the step shape [m]."""

    dt: float = CONTROL_PERIOD_S
    reach: float = 2.0
    approach: float = 1.0
    squeeze: float = 2.0
    # the box lifting off and landing shift its weight between the floor and the palms;
    # the CoM follows that shift with a lag, so both go slowly (paper run, balancing point
    # against its reference, max over the held phases: incline 1.5 s, lower 1.5 s: 21.8 mm;
    # lower 3.0 s: 15.2 mm; lower 5.0 s: 13.2 mm; and incline 2.5 s: 14.2 mm, p95 7.9 mm).
    # Incline 2.5 -> 3.5 s (2026-12-18, one or two runs each): 2 x 10 deg 11.8 -> 10.5 and
    # 10.6 mm, mean 2.9 -> 2.7 mm, p95 6.6 -> 6.1-6.2 mm; 4 x 15 deg 9.5-9.8 -> 9.9 mm;
    # 2 x 5 deg 9.1 -> 9.4 mm; 4 x 7 deg 10.4-10.5 -> 10.5 mm. At 4.5 s: 2 x 10 deg 9.6 and
    # 9.9 mm but 4 x 15 deg 10.4 mm, and its box 12 mm less far sideways.
    incline: float = 3.5
    rotate: float = 2.5
    lower: float = 5.0
    settle: float = 0.5
    shift: float = 1.5
    step_shift: float = 2.5    # CoM shifts under the hands on the box: slow, the arms follow
    swing: float = 1.2
    land: float = 0.5          # after a touch-down, before the CoM moves on: the controller
                               # ramps the landed foot's load in over 0.5 s (moving at once,
                               # the CoM trailed its reference sideways by 12 mm)
    unload: float = 1.0
    release: float = 1.0
    retract: float = 2.0
    hold: float = 3.0          # end of a piece: the box held still while the next is planned
    lead_in: float = 1.5       # start of the next piece, the same hold: it replaces the running
                               # piece wherever that is in its hold when it arrives
    standoff: float = 0.04     # palm distance from the face before and after the grasp [m]
    step_lift: float = 0.03    # swing foot height [m]
    stance_margin: float = 0.040   # single-support CoM target inside the inner sole edge [m]
    step_lean: float = 0.06        # CoM forward of the feet centre before stepping [m]
    narrow: float = 0.033          # each foot this much inward before the grasp [m]
    lean: tuple[float, float] = (1.0, 1.0)   # CoM shift per mean palm shift (x, y) while
                                             # the box is held: the whole body follows the
                                             # palms (the arms alone reach too little)


@dataclasses.dataclass
class PivotPlan:
    """The plan and its numbers."""

    plan: Plan
    sequences: list[PivotSequence]
    boxes: list[Box]                     # the box at the start and after each sequence
    steps: list[float]                   # forward length of each robot motion phase [m]
    phases: list[tuple[str, float, float]]   # (name, start, end) [s]
    parameters: PivotParameters
    box_path: np.ndarray                 # (N, 12) expected box centre [m] and rotation

    @property
    def predicted_displacement(self) -> dict:
        """Rigid-body displacement of the box over the whole task (x, y [m], yaw [rad])."""
        return displacement(self.boxes[0], self.boxes[-1])

    def summary(self) -> dict:
        """Numbers for logs, the latched summary topic and reports (JSON-ready)."""
        return {
            'parameters': dataclasses.asdict(self.parameters),
            'duration_s': self.plan.duration,
            'predicted_displacement': self.predicted_displacement,
            'predicted_after_each_sequence': [displacement(self.boxes[0], b)
                                              for b in self.boxes[1:]],
            'boxes': [{'centre': b.centre.tolist(), 'yaw': b.yaw} for b in self.boxes],
            'box_size': [self.boxes[0].width, self.boxes[0].depth, self.boxes[0].height],
            'vertices': [s.vertex.tolist() for s in self.sequences],
            'sides': [s.side for s in self.sequences],
            'steps_m': self.steps,
            'phases': [list(p) for p in self.phases],
        }


def _se3(pose: np.ndarray) -> pin.SE3:
    return pin.XYZQUATToSE3(np.asarray(pose, float))


def _xyzquat(pose: pin.SE3) -> np.ndarray:
    return np.asarray(pin.SE3ToXYZQUAT(pose), float)


def _box_se3(box: Box) -> pin.SE3:
    return pin.SE3(box.rotation, box.centre)


def _between(a_l, b_l, a_r, b_r):
    """s -> (left, right) poses interpolated from (a_l, a_r) to (b_l, b_r) on SE(3)."""
    pa_l, pb_l, pa_r, pb_r = (_se3(p) for p in (a_l, b_l, a_r, b_r))
    return lambda s: (_xyzquat(pin.SE3.Interpolate(pa_l, pb_l, s)),
                      _xyzquat(pin.SE3.Interpolate(pa_r, pb_r, s)))


def _merge(phases: list) -> list:
    """Consecutive phases of the same name joined."""
    out: list = []
    for name, a, c in phases:
        if out and out[-1][0] == name:
            out[-1] = (name, out[-1][1], c)
        elif c > a:
            out.append((name, a, c))
    return out


def hold_start(plan: Plan) -> float:
    """Time [s] at which the plan's final 'hold' begins (the replace point of the next
    piece: any time inside the hold matches it, the references are constant there)."""
    k = plan.n
    while k > 1 and plan.phase[k - 1] == 'hold':
        k -= 1
    return k * plan.dt


class _Builder:
    """Accumulates per-sample references segment by segment."""

    def __init__(self, start: StartState, dt: float, box: Box) -> None:
        self.dt = dt
        self.box = box
        self.com = np.array(start.com, float)
        self.waist0, self.com0 = np.array(start.waist, float), np.array(start.com, float)
        self.feet = {'left': np.array(start.left_sole, float),
                     'right': np.array(start.right_sole, float)}
        self.hands = {'left': np.array(start.left_hand, float),
                      'right': np.array(start.right_hand, float)}
        self.rows: dict[str, list] = {k: [] for k in (
            'com', 'waist', 'left_foot', 'right_foot', 'left_hand', 'right_hand', 'support',
            'impedance', 'phase', 'box', 'force')}
        self.phases: list[tuple[str, float, float]] = []
        self.grasp_centre: np.ndarray | None = None   # mean palm position at the grasp
        self.lean = np.zeros(2)                        # CoM shift / hand shift (x, y)
        self.force_scale = 1.0                         # f_xd of this sample / grasp force
        self.lift = 0.03                               # swing foot height [m]
        # task bookkeeping across pieces (set by PivotPlanner.begin / sequence)
        self.params: PivotParameters | None = None
        self.last_step_box = box                       # the box when the robot last stepped
        self.steps: list[float] = []                   # robot motion phase lengths [m]
        self.sequences_done = 0
        self.last_sequence: PivotSequence | None = None
        self.home: tuple = ()                          # hands and feet centre at the start
        self._append('reach', SUPPORT_DOUBLE, False)

    @property
    def time(self) -> float:
        return (len(self.rows['com']) - 1) * self.dt

    def restart(self) -> None:
        """Start a new piece of plan whose sample 0 is the last sample of the previous one."""
        last = {k: v[-1] for k, v in self.rows.items()}
        self.rows = {k: [v] for k, v in last.items()}
        self.phases = []

    def _append(self, name: str, support: int, impedance: bool) -> None:
        r = self.rows
        com = self.com.copy()
        if self.grasp_centre is not None:
            # the whole body leans with the hands (the arms alone do not reach far enough)
            shift = 0.5 * (self.hands['left'][:2] + self.hands['right'][:2]) - \
                self.grasp_centre[:2]
            com[:2] += self.lean * shift
        r['com'].append(com)
        waist = self.waist0.copy()
        waist[:2] += self.com[:2] - self.com0[:2]   # the waist follows the CoM over the floor
        r['waist'].append(waist)
        r['left_foot'].append(self.feet['left'].copy())
        r['right_foot'].append(self.feet['right'].copy())
        r['left_hand'].append(self.hands['left'].copy())
        r['right_hand'].append(self.hands['right'].copy())
        r['support'].append(support)
        r['impedance'].append(impedance)
        r['force'].append(self.force_scale)
        r['phase'].append(name)
        r['box'].append(np.concatenate([self.box.centre, self.box.rotation.ravel()]))

    def add(self, name: str, seconds: float, support: int = SUPPORT_DOUBLE, com_to=None,
            swing: tuple[str, np.ndarray] | None = None, hands=None, box_path=None,
            impedance: bool = False, force_to: float | None = None) -> None:
        """One segment: the CoM (xy) to ``com_to``, a foot to its target along a low arc,
        the hands along ``hands(s) -> (left, right)`` poses, the box (expected) along
        ``box_path(s)``, the grip force set point to ``force_to`` (a fraction of the grasp
        force), all with a smoothstep."""
        n = max(1, int(round(seconds / self.dt)))
        t0 = self.time
        com_from = self.com.copy()
        foot_from = self.feet[swing[0]].copy() if swing else None
        force_from = self.force_scale
        for i in range(1, n + 1):
            s = float(smoothstep(np.array(i / n)))
            if com_to is not None:
                self.com[:2] = com_from[:2] + s * (np.asarray(com_to)[:2] - com_from[:2])
            if swing is not None:
                foot, target = swing
                pose = foot_from.copy()
                pose[:3] = foot_from[:3] + s * (target[:3] - foot_from[:3])
                pose[2] += self.lift * math.sin(math.pi * i / n) ** 2
                self.feet[foot] = pose
            if box_path is not None:
                self.box = box_path(s)
            if force_to is not None:
                self.force_scale = force_from + s * (force_to - force_from)
            if hands is not None:
                self.hands['left'], self.hands['right'] = hands(s)
            self._append(name, support, impedance)
        if swing is not None:
            self.feet[swing[0]] = np.array(swing[1], float)
        if self.phases and self.phases[-1][0] == name:
            self.phases[-1] = (name, self.phases[-1][1], self.time)
        else:
            self.phases.append((name, t0, self.time))

    def stop_lean(self) -> None:
        """Fold the current lean into the CoM reference and stop following the hands."""
        if self.grasp_centre is not None:
            shift = 0.5 * (self.hands['left'][:2] + self.hands['right'][:2]) - \
                self.grasp_centre[:2]
            self.com[:2] += self.lean * shift
        self.grasp_centre = None

    def start_lean(self, lean) -> None:
        """From now on the CoM follows the mean palm motion by ``lean`` (while held)."""
        self.grasp_centre = 0.5 * (self.hands['left'][:3] + self.hands['right'][:3])
        self.lean = np.asarray(lean, float)

    def plan(self, task_id: str, force: float) -> Plan:
        """The piece built since the last :meth:`restart` (``box_path`` attached)."""
        r = self.rows
        n = len(r['com'])
        imp = np.array(r['impedance'], bool)
        # sample 0 is where the piece starts: it belongs to its first segment (the first
        # piece's start row was labelled 'reach' before its narrow stance, and a task's
        # first status then named a phase that comes later)
        phase = list(r['phase'])
        if len(phase) > 1:
            phase[0] = phase[1]
        plan = Plan(task_id=task_id, dt=self.dt, com=np.array(r['com']),
                    waist=np.array(r['waist']), left_foot=np.array(r['left_foot']),
                    right_foot=np.array(r['right_foot']), support=np.array(r['support'], int),
                    left_hand=np.array(r['left_hand']), right_hand=np.array(r['right_hand']),
                    hands_active=np.ones(n, bool), impedance_enabled=imp,
                    impedance_force=float(force) * np.array(r['force']),
                    impedance_mass=np.full(n, PAPER_IMPEDANCE_MASS),
                    impedance_damping=np.full(n, PAPER_IMPEDANCE_DAMPING),
                    phase=phase)
        plan.box_path = np.array(r['box'])
        return plan


def _offset_along(pose: pin.SE3, local_y: float) -> pin.SE3:
    """The pose moved by ``local_y`` along its own y axis (the palm normal) [m]."""
    return pin.SE3(pose.rotation, pose.translation + pose.rotation @ np.array([0.0, local_y,
                                                                               0.0]))


class PivotPlanner:
    """Plans the pivot task (see the module docstring)."""

    def __init__(self, timing: PivotTiming = PivotTiming()) -> None:
        self.timing = timing
        self.geometry = robot_geometry()
        self._grasp_cache: dict = {}

    def check_box(self, box: Box, start: StartState) -> None:
        """The box must stand flat in front of the robot, within the arms' range.

        Raises:
            PivotError: with the measured position and the valid range.
        """
        for name, value in (('width', box.width), ('depth', box.depth), ('height', box.height)):
            if not (math.isfinite(value) and value > 0.0):
                raise PivotError(f'box {name} = {value}; it must be a positive size')
        if not np.all(np.isfinite(box.centre)):
            raise PivotError('the box pose is not finite')
        if box.tilt() > 2.0 * DEG:
            raise PivotError(f'the box is tilted by {box.tilt() / DEG:.1f} deg; it must stand '
                             f'flat (within 2 deg) to start a pivot')
        ahead, lateral, yaw = self._box_in_robot_frame(box, start)
        lo, hi = BOX_AHEAD_RANGE
        if not lo <= ahead <= hi or abs(lateral) > BOX_LATERAL_MAX:
            raise PivotError(f'the box centre is {ahead:.3f} m ahead and {lateral:+.3f} m to the '
                             f'side of the feet; the arms reach boxes {lo:.2f}..{hi:.2f} m ahead '
                             f'and within {BOX_LATERAL_MAX:.2f} m to the side')
        if abs(yaw) > BOX_YAW_MAX:
            raise PivotError(f'the box is turned {yaw / DEG:.0f} deg from the robot heading; '
                             f'valid: within {BOX_YAW_MAX / DEG:.0f} deg')
        if not 0.2 <= box.width <= 0.5:
            raise PivotError(f'box width {box.width:.3f} m; the hands grasp boxes 0.20..0.50 m '
                             f'wide')

    @staticmethod
    def _robot_frame(start: StartState) -> tuple[np.ndarray, float]:
        """Feet centre (x, y) and heading [rad] of the robot."""
        centre = 0.5 * (np.asarray(start.left_sole[:2]) + np.asarray(start.right_sole[:2]))
        yaw = 0.5 * sum(yaw_of(_se3(p).rotation) for p in (start.left_sole, start.right_sole))
        return centre, yaw

    def _box_in_robot_frame(self, box: Box, start: StartState) -> tuple[float, float, float]:
        centre, yaw = self._robot_frame(start)
        d = box.centre[:2] - centre
        c, s = math.cos(yaw), math.sin(yaw)
        dyaw = (box.yaw - yaw + math.pi / 2.0) % math.pi - math.pi / 2.0  # a box is symmetric
        return float(c * d[0] + s * d[1]), float(-s * d[0] + c * d[1]), float(dyaw)

    def _grasps(self, box: Box, start: StartState, height: float) -> tuple[pin.SE3, pin.SE3]:
        """box_M_gripper of both palms: face centres at ``height``, orientations from an arm
        IK of the robot standing in front of the box."""
        ahead, lateral, _ = self._box_in_robot_frame(box, start)
        # solved for the inputs rounded to the mm, so that a cached solution is the one any
        # input of its bin gives: solved for the first input of the bin, the poses depended
        # on which request came first (a run planned once on the robot as the request found
        # it, then at its start time, took the first plan's: runs differed by 1e-10 rad)
        key = (round(ahead, 3), round(lateral, 3), round(box.width, 3), round(height, 3))
        if key not in self._grasp_cache:
            ahead_mm, lateral_mm, width_mm, height_mm = key
            self._grasp_cache[key] = grasp_poses(ahead_mm, width_mm, height_mm, lateral_mm)
        left_rel, right_rel = self._grasp_cache[key]
        centre, yaw = self._robot_frame(start)
        world_M_robot = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, yaw),
                                np.array([centre[0], centre[1], 0.0]))
        floor = float(0.5 * (start.left_sole[2] + start.right_sole[2]))
        box_M = _box_se3(box).inverse()
        out = []
        for rel, sign in ((left_rel, 1.0), (right_rel, -1.0)):
            world = world_M_robot * _se3(rel)
            # the palm centre exactly on the face, at the grasp height over the floor
            on_face = box.point((0.0, sign * box.width / 2.0, 0.0))
            on_face[2] = floor + height
            out.append(box_M * pin.SE3(world.rotation, on_face))
        return out[0], out[1]

    def begin(self, box: Box, start: StartState, params: PivotParameters,
              task_id: str, hold: float | None = None) -> tuple[Plan, '_Builder']:
        """First piece: reach, approach, squeeze, then hold the box (``hold`` seconds).

        Returns the piece and the task state to continue from.

        Raises:
            PivotError: bad parameters or a box out of reach (nothing is planned).
        """
        self.check_box(box, start)
        params.validate(box)
        tm = self.timing
        b = _Builder(start, tm.dt, box)
        b.lift = tm.step_lift
        b.params = params
        grasp_l, grasp_r = self._grasps(box, start, params.grasp_height)
        m = _box_se3(box)
        contact_l, contact_r = _xyzquat(m * grasp_l), _xyzquat(m * grasp_r)
        out_l = _xyzquat(_offset_along(_se3(contact_l), tm.standoff))
        out_r = _xyzquat(_offset_along(_se3(contact_r), -tm.standoff))
        b.home = (b.hands['left'].copy(), b.hands['right'].copy(),
                  0.5 * (b.feet['left'][:3] + b.feet['right'][:3]))
        if tm.narrow > 0.0:
            self._narrow_stance(b, tm.narrow)
        b.add('reach', tm.reach, com_to=self._feet_centre(b),
              hands=_between(b.hands['left'], out_l, b.hands['right'], out_r))
        b.add('approach', tm.approach, hands=_between(out_l, contact_l, out_r, contact_r))
        b.add('squeeze', tm.squeeze, impedance=True)
        b.start_lean(tm.lean)
        b.add('hold', tm.hold if hold is None else hold, impedance=True)
        return b.plan(task_id, params.grasp_force), b

    def sequence(self, b: '_Builder', box: Box, task_id: str,
                 hold: float | None = None) -> Plan:
        """Next piece from the task state ``b``: one sequence about the next vertex for the
        box as it is now (``box``, measured), the robot motion phase when triggered (the box
        more than D ahead of the last stance, and another sequence to come), then a hold. The grasp is re-anchored on the box as it is, so slip and lag of earlier
        sequences do not accumulate."""
        tm, params = self.timing, b.params
        b.restart()
        b.add('hold', tm.lead_in if hold is None else 0.0, impedance=True)
        # the previous sequence left the body leaning with the box; back over the feet centre
        # (hands kept on the box) so that every sequence starts from the same posture
        b.stop_lean()
        centre = self._feet_centre(b)
        if np.linalg.norm(b.com[:2] - centre) > RECENTRE_TOLERANCE:
            b.add('recentre', tm.step_shift, com_to=centre, impedance=True)
        b.start_lean(tm.lean)
        side = 'right' if b.sequences_done % 2 == 0 else 'left'
        phi = -params.rotation if side == 'right' else params.rotation
        seq = PivotSequence(box, side, params.inclination, phi, params.axis_angle)
        m_inv = _box_se3(box).inverse()
        grasp_l = m_inv * _se3(b.hands['left'])
        grasp_r = m_inv * _se3(b.hands['right'])
        for stage in ('incline', 'rotate', 'lower'):
            # the box of a sample, asked for twice (its pose, then the palms on it)
            path = functools.lru_cache(maxsize=1)(functools.partial(seq.box_at, stage))

            def held(s, p=path):
                m = _box_se3(p(s))
                return _xyzquat(m * grasp_l), _xyzquat(m * grasp_r)
            b.add(stage, getattr(tm, stage), impedance=True, box_path=path, hands=held)
        b.add('settle', tm.settle, impedance=True)
        b.sequences_done += 1
        _, yaw = self._robot_frame(StartState(b.com, b.feet['left'], b.feet['right'],
                                              b.waist0))
        moved = displacement(b.last_step_box, seq.end())
        forward = math.cos(yaw) * moved['x'] + math.sin(yaw) * moved['y']
        # the robot moves to go on manipulating (paper §IV-B): not after the last sequence
        if forward > params.step_trigger and b.sequences_done < params.sequences:
            length = min(forward, MAX_STEP)
            b.stop_lean()
            self._step(b, length, yaw)
            b.start_lean(tm.lean)
            b.steps.append(length)
            b.last_step_box = seq.end()
        b.add('hold', tm.hold if hold is None else hold, impedance=True)
        b.last_sequence = seq
        return b.plan(task_id, params.grasp_force)

    def finish(self, b: '_Builder', task_id: str, lead_in: float | None = None) -> Plan:
        """Last piece: grip force down, palms off the faces, arms back, CoM centred."""
        tm = self.timing
        b.restart()
        b.add('hold', tm.lead_in if lead_in is None else lead_in, impedance=True)
        b.stop_lean()
        l_now, r_now = b.hands['left'], b.hands['right']
        off_l = _xyzquat(_offset_along(_se3(l_now), tm.standoff))
        off_r = _xyzquat(_offset_along(_se3(r_now), -tm.standoff))
        # the grip force set point ramps down first: switching the impedance off under load
        # would let both palms spring back in one tick and drag the box
        b.add('release', tm.unload, impedance=True, force_to=0.0)
        b.add('release', tm.release, hands=_between(l_now, off_l, r_now, off_r))
        home_l, home_r, feet0 = b.home
        moved = 0.5 * (b.feet['left'][:3] + b.feet['right'][:3]) - feet0
        home_l, home_r = home_l.copy(), home_r.copy()
        home_l[:3] += moved
        home_r[:3] += moved
        b.add('retract', tm.retract, com_to=self._feet_centre(b),
              hands=_between(off_l, home_l, off_r, home_r))
        return b.plan(task_id, b.params.grasp_force)

    def plan(self, box: Box, start: StartState, params: PivotParameters,
             task_id: str = 'pivot') -> PivotPlan:
        """The whole task open loop, as one plan: every sequence on the predicted box (no
        holds). What a dry run reports; execution re-plans each sequence on the measured box.

        Raises:
            PivotError: bad parameters or a box out of reach (nothing is planned).
        """
        first, b = self.begin(box, start, params, task_id, hold=0.0)
        pieces, phases, boxes, seqs = [first], list(b.phases), [box], []
        current = box
        for _ in range(params.sequences):
            t0 = sum(p.duration for p in pieces)
            pieces.append(self.sequence(b, current, task_id, hold=0.0))
            phases += [(n, a + t0, c + t0) for n, a, c in b.phases]
            seqs.append(b.last_sequence)
            current = b.last_sequence.end()
            boxes.append(current)
        t0 = sum(p.duration for p in pieces)
        pieces.append(self.finish(b, task_id, lead_in=0.0))
        phases += [(n, a + t0, c + t0) for n, a, c in b.phases]
        plan = concatenate(pieces)
        plan.validate()
        return PivotPlan(plan, seqs, boxes, list(b.steps), _merge(phases), params,
                         np.concatenate([first.box_path] + [p.box_path[1:] for p in pieces[1:]]))

    def _feet_centre(self, b: _Builder) -> np.ndarray:
        """Centre of the two sole rectangles (x, y) [m]."""
        pts = [self._sole_centre(b.feet[side], sign)
               for side, sign in (('left', 1.0), ('right', -1.0))]
        return 0.5 * (pts[0] + pts[1])

    def _sole_centre(self, sole: np.ndarray, sign: float) -> np.ndarray:
        g = self.geometry
        pose = _se3(sole)
        local = np.array([(g.foot_front - g.foot_back) / 2.0,
                          sign * (g.foot_outer - g.foot_inner) / 2.0, 0.0])
        return (pose.translation + pose.rotation @ local)[:2]

    def _narrow_stance(self, b: _Builder, inward: float) -> None:
        """Before the grasp: each foot ``inward`` [m] towards the other (hands free). The
        steps of the robot motion phase then need that much less sideways CoM motion under
        the hands, which stay on the box."""
        tm = self.timing
        for stance, swing, support, sign in (('right', 'left', SUPPORT_RIGHT, -1.0),
                                             ('left', 'right', SUPPORT_LEFT, 1.0)):
            b.add('stance', tm.shift, com_to=self._sole_centre(b.feet[stance], sign))
            b.add('stance', tm.settle)
            pose = _se3(b.feet[swing])
            target = b.feet[swing].copy()
            target[:3] = pose.translation + pose.rotation @ np.array([0.0, sign * inward, 0.0])
            b.add('stance', tm.swing, support=support, swing=(swing, target))
        b.add('stance', tm.shift, com_to=self._feet_centre(b))

    def _over_stance(self, sole: np.ndarray, sign: float) -> np.ndarray:
        """CoM target (x, y) for single support: over the sole's centre line in x, only
        ``stance_margin`` inside its inner edge in y. The hands stay on the box while the body
        shifts; the arms do not reach the 95 mm of a shift to the sole centre."""
        g = self.geometry
        pose = _se3(sole)
        local = np.array([(g.foot_front - g.foot_back) / 2.0,
                          -sign * (g.foot_inner - self.timing.stance_margin), 0.0])
        return (pose.translation + pose.rotation @ local)[:2]

    def _step(self, b: _Builder, length: float, yaw: float) -> None:
        """Robot motion phase, hands kept where they are on the box: the CoM first forward
        towards the box (the arms get their slack back), then onto the right foot, the left
        foot forward, onto the left foot, the right foot beside it, the CoM centred."""
        tm = self.timing
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        forward = heading * length
        ahead = self._feet_centre(b) + heading[:2] * min(length, tm.step_lean)
        b.add('step', tm.shift, com_to=ahead, impedance=True)
        for stance, swing, support in (('right', 'left', SUPPORT_RIGHT),
                                       ('left', 'right', SUPPORT_LEFT)):
            sign = 1.0 if stance == 'left' else -1.0
            over = self._over_stance(b.feet[stance], sign)
            # keep the forward lean, move sideways only as far as the stance sole needs
            along = float(heading[:2] @ (b.com[:2] - over))
            b.add('step', tm.step_shift, com_to=over + heading[:2] * along, impedance=True)
            b.add('step', tm.settle, impedance=True)   # the measured CoM arrives
            target = b.feet[swing].copy()
            target[:3] += forward
            b.add('step', tm.swing, support=support, swing=(swing, target), impedance=True)
            b.add('step', tm.land, impedance=True)     # the landed foot takes its share
        b.add('step', tm.step_shift, com_to=self._feet_centre(b), impedance=True)
