"""The ROS-free controller: idle stance, plan execution, impedance, balance, safety.

Each tick takes the measured state (configuration and wrist/ankle wrenches) and returns the
30 joint position commands. The whole-body reference is integrated by
:class:`WholeBodyController` (RMC); the measured state closes three loops: the hand
impedance (eq. 4, wrist forces), the static balancing point (CoM reference shifted so that
it sits at the centre of the support polygon), and the safety checks (measured CoM inside
the support polygon, QP success). A gravity feed-forward turns the static joint torques of
the reference posture into position offsets τ/kp for the servos.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.mujoco_scene import SERVO_KP, SERVO_KV
from hrp2_description.quaternion import quat_xyzw_to_matrix, rotation_vectors_between
from hrp2_description.robot_model import configuration, half_sitting_joint_positions, \
    robot_geometry
from hrp2_tasks.balance import (
    GRAVITY, com_for_balancing_point, convex_hull, polygon_centre, polygon_margin, sole_corners,
    static_balancing_point)
from rmc_controller.impedance import PAPER_WINDOW, ForceWindow, HandImpedance
from hrp2_tasks.plan import SUPPORT_LEFT, SUPPORT_RIGHT, Plan, PlanError
from rmc_controller.wbc import QpResult, Targets, WbcGains, WholeBodyController, vector_norm

NO_FORCE = np.zeros(3)   # what a missing F/T sensor reads (read only)
NO_FORCE.flags.writeable = False


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Controller settings (units in the names)."""

    gains: WbcGains = WbcGains()
    com_abort_margin_m: float = 0.02      # abort when the CoM is this far outside the polygon
    start_tolerance_com_m: float = 0.03   # a plan must start this close to the reference
    start_tolerance_foot_m: float = 0.01
    gravity_feedforward: bool = True
    servo_kp: float = SERVO_KP            # [N*m/rad] to turn torques into position offsets
    servo_kv: float = SERVO_KV            # [N*m*s/rad] damping whose lag is fed forward
    static_balancing: bool = True         # shift the CoM for the hand forces (Harada's static
                                          # balancing point); off only for comparisons
    # low-pass factors per tick of the SBP CoM shift (its rate is fed forward to the CoM).
    # Forward (x) it stays slow: leaning into a held object pushes it, which asks for more
    # lean (squeezing a fixed box, 0.02 oscillated by 35 mm). Sideways the grip impedance
    # yields, so on both feet it is 3x faster: the box's landing swings the wrist forces
    # within 0.45 s (0.1 oscillated in a pivot). In a step the hand forces swing with the
    # feet; followed that fast, they took the CoM to 18 mm from the sole's edge.
    balance_filter: float = 0.01
    balance_filter_lateral: float = 0.03
    # catch-up: the box's lift-off and landing, and the palms' contacts in the holds, swing
    # the hand forces within 0.25-0.5 s, and the slow filters lagged them by 7-8 mm of the
    # balancing point's 10 mm peaks. On both feet outside a step, a gap beyond 4 mm between
    # the shift and what the forces ask for raises the factors, fully at 8 mm, to 0.015
    # forward and 0.08 sideways; small gaps keep the slow factors. Forward at 0.03, the
    # squeeze of a fixed box ran away (the balancing point 61 mm off; 5.5 mm at 0.015, 4.7
    # without). Peak of the balancing point's error while the box is held (2026-12-21,
    # before -> after, clean clones' e2e runs): 4 x 15 deg 9.8-10.3 -> 9.9 mm (9.2 alone),
    # 2 x 10 deg 10.2-10.6 -> 8.6 mm, 2 x 5 deg 9.4 -> 7.9 mm. At 0.03 forward, alone:
    # 9.4-9.5, 8.7 and 8.0 mm.
    # From 3 mm, full at 6: 9.7 mm; in the steps' double support too (0.03 and 0.08, or
    # 0.03 and 0.05): 10.4 and 9.9 mm, in the steps (4 x 15 deg).
    balance_catch_up_m: float = 0.004
    balance_filter_fast: float = 0.015
    balance_filter_lateral_fast: float = 0.08
    swing_feedback: float = 0.08          # per-tick integral gain on the measured swing-foot
                                          # position error (servo compliance compensation)
    max_swing_correction_m: float = 0.02
    landed_correction_decay: float = 0.02   # per tick at full weight on the landed foot
    feedforward_filter: float = 0.1       # low-pass factor per tick of the gravity offsets
    max_balance_shift_m: float = 0.05
    sideways_compliance: bool = True      # both palms yield together to an unequal squeeze
    sideways_stiffness: float = 2000.0    # [N/m] its spring back to the planned hand poses
    max_sideways_m: float = 0.003         # how far it may yield (more lets the box slide
                                          # sideways instead of turning about its vertex)
    # stepping with the hands on an object (the pivot's robot motion phase): the samples of a
    # step are its single support and the double support within stepping_window_s of it.
    # At a touch-down the feed-forward gave the landed foot its share of the weight from
    # where the CoM is (31 % there) within 0.1 s: the position-controlled leg pushed, the
    # ankle read half the weight 0.1 s later and the body swayed 17 mm sideways, 12 mm off
    # its reference. So in a step a landed foot's share ramps in, and the feet's vertical
    # targets follow the measured load difference (Kajita's foot force difference control);
    # the forward balancing-point filter is faster, as the hand forces swing with the body.
    stepping_window_s: float = 3.0
    landing_share_ramp_s: float = 0.5     # a landed foot's share rises to its own this fast
    foot_force_gain: float = 0.0005       # [m/(N s)] foot height difference per N of error
    foot_force_leak_s: float = 1.0        # the difference returns to 0 with this time constant
    max_foot_height_difference_m: float = 0.005
    balance_filter_stepping: float = 0.02
    # the box stands on the floor while the robot steps; the palms, carried with the body's
    # sway and bob, lifted it by 2 to 27 N (of its 29 N) within 0.6 s, which swung the
    # balancing point faster than its filter follows. In a step both palms yield together
    # along the faces, forward and up, to keep the forces they had when the step began: an
    # admittance on the raw forces (on the grip's 20-sample mean with c = 300 N s/m it
    # oscillated against the stiff contact), springing back to the plan afterwards. The
    # lift then stayed within 8-23 N. Limited to 3 mm: at 5 mm a 7-degree pivot's steps
    # reached 12.3 mm of balancing-point error (the palms came to carry 27 of the box's
    # 29 N, then 8 N 30 ms later), 10.4-10.5 mm at 3 mm, 15.3 mm at 10 mm (4-sequence runs).
    stepping_face_mass: float = 10.0          # [kg] (c dt / m < 1: the Euler step is stable)
    stepping_face_damping: float = 1000.0     # [N s/m]
    stepping_face_stiffness: float = 2000.0   # [N/m]
    max_stepping_face_m: float = 0.003
    # a swing foot lands up to 80 ms before its plan ends, the stance leg sagging under the
    # weight; the plan's last 1-2 mm of descent then pushed the leg into the floor (10 kN/s
    # at the contact). In a step with the hands on an object, a swing foot whose ankle reads
    # more than this while its plan still lowers it descends no further, and its servo
    # correction stops integrating.
    touchdown_force_n: float = 20.0
    # in a step with the hands on an object the measured CoM trailed its reference sideways
    # by up to 12 mm after a touch-down and sagged 5 mm off it in single support (servo and
    # ankle compliance: the reference model does not see it). There, this share of the
    # measured error is added to the reference, low-passed per tick and limited; outside a
    # step it fades out at com_feedback_fade per tick. (Integrated instead, 0.005 per tick,
    # it overshot: 14.0 mm; a share of 0.3: 10.3 mm, 0.6: 9.1-9.3, 0.8-1.0: 10.1-10.2 and
    # 11.3-11.7 mm in the hold after the steps; 3-sequence runs.)
    com_feedback: float = 0.6
    com_feedback_filter: float = 0.1
    max_com_feedback_m: float = 0.01
    com_feedback_fade: float = 0.01
    end_hold_s: float = 30.0              # a plan that ends with the hands on an object
                                          # holds its last sample this long for the next
                                          # plan (see ControllerCore.holds_its_end)


@dataclasses.dataclass
class TickOutput:
    """What one tick produced (for the command and /wbc/state)."""

    command: np.ndarray
    qp: QpResult
    com: np.ndarray
    com_reference: np.ndarray
    balancing_point: np.ndarray
    balancing_point_reference: np.ndarray   # (2,) the plan's CoM reference xy [m]
    balance_shift: np.ndarray               # (2,) CoM reference shift for the hand forces [m]
    support_polygon: np.ndarray
    com_margin: float
    hand_forces: np.ndarray
    task_errors: dict[str, float]
    phase: str
    progress: float
    event: str = ''


def _refuse_beyond(plan: Plan, distance: np.ndarray, limit: float, what: str,
                   relation: str) -> None:
    """PlanError naming the first sample whose ``distance`` exceeds ``limit``, if any."""
    beyond = distance > limit
    if np.any(beyond):
        k = int(np.argmax(beyond))
        raise PlanError(f'sample {k} ({k * plan.dt:.2f} s): {what} is {distance[k]:.3f} m '
                        f'{relation} {limit:.3f} m (unreachable)')


class ControllerCore:
    """Stands, executes plans, aborts safely (see module docstring)."""

    def __init__(self, config: ControllerConfig = ControllerConfig()) -> None:
        self.config = config
        self.wbc = WholeBodyController(config.gains)
        self.model = self.wbc.model
        self.data_meas = self.model.createData()
        self.geometry = robot_geometry()
        self.posture = half_sitting_joint_positions()
        self.hold_frames: dict[str, pin.SE3] = {}
        self._hold_reference()
        self.com_height = float(self.wbc.com[2])
        self.plan: Plan | None = None
        self.plan_start = 0.0
        self.scheduled: tuple[Plan, float] | None = None   # a plan and when it starts [s]
        self.mode = 'idle'
        self.reason = ''
        # one impedance for the internal (grip) force: both palms move by the same x_H along
        # their inward normals, driven by the mean of the two pressing forces. Per-hand
        # force regulation would cancel every net push the manipulation needs (a box tilted
        # on its vertex needs ~7 N more on one side), integrating it into a common drift.
        self.grip = HandImpedance(dt=config.gains.dt)
        # the other mode of the two palms: both move the same way along the grasp normal,
        # driven by half the difference of the pressing forces, with a spring back to the
        # plan. It yields to a squeeze that turns unequal (a palm rolling onto another edge
        # of the box pushed the robot sideways by 22 N for 0.8 s) without cancelling the
        # steady difference a tilted box needs (that stays as a few mm of offset).
        self.sideways = HandImpedance(dt=config.gains.dt, desired_force=0.0,
                                      stiffness=config.sideways_stiffness,
                                      max_offset=config.max_sideways_m)
        # in a step: both palms along the faces (the box's horizontal tangent and the
        # vertical), each driven by the sum of the palms' forces along it
        self.along_faces = [HandImpedance(dt=config.gains.dt, desired_force=0.0, window=1,
                                          mass=config.stepping_face_mass,
                                          damping=config.stepping_face_damping,
                                          stiffness=config.stepping_face_stiffness,
                                          max_offset=config.max_stepping_face_m)
                            for _ in range(2)]
        self._was_stepping = False
        self._touched_z: dict[str, float] = {}   # swing foot -> target height at touch-down
        self.com_feedback = np.zeros(2)   # CoM reference offset for the measured error [m]
        self.balance_shift = np.zeros(2)
        self._posture_indices: dict[tuple[str, ...], list[int]] = {}
        self._polygon_cache: tuple = (None, None, None)  # key, polygon, centre
        self.swing_correction = {'l_sole': np.zeros(3), 'r_sole': np.zeros(3)}
        self.foot_height_difference = 0.0   # left minus right vertical target offset [m]
        self._landed_at = {'l_sole': -math.inf, 'r_sole': -math.inf}
        self._constrained: tuple[str, ...] = ('l_sole', 'r_sole')
        self._stepping_plan: tuple = (None, np.zeros(0, bool))   # plan, its step samples
        self._twists_plan: tuple = (None, {})     # plan, its limbs' twists (_sample_twists)
        self.gravity_offset = self._gravity_offsets(('l_sole', 'r_sole'))
        self._forces = ForceWindow(PAPER_WINDOW)
        pin.computeSubtreeMasses(self.model, self.data_meas)
        self._hand_frame_ids = {s: (self.model.getFrameId(f'{s}_hand_link'),
                                    self.model.getFrameId(f'{s}_gripper')) for s in 'lr'}
        self.hand_mass = {s: float(self.data_meas.mass[self.model.getJointId(f'{s}_wrist_pitch')])
                          for s in 'lr'}

    # -- plans ----------------------------------------------------------------------------
    def check_plan(self, plan: Plan) -> None:
        """What a plan must satisfy wherever the robot is: :meth:`Plan.validate`, every
        foot within its leg's reach of the hip and every hand within its arm's reach of the
        chest joint (the shoulder's distance from it plus the stretched arm: the chest may
        pitch) at every sample. It reads only the robot's geometry, so it may run on another
        thread while the controller ticks.

        Raises:
            PlanError: with the reason.
        """
        plan.validate()
        g = self.geometry
        leg = g.thigh_length + g.shank_length
        waist_rot = quat_xyzw_to_matrix(plan.waist[:, 3:])
        for side, arr in (('l', plan.left_foot), ('r', plan.right_foot)):
            hip = plan.waist[:, :3] + waist_rot @ np.array(
                [0.0, g.hip_offset_y if side == 'l' else -g.hip_offset_y, 0.0])
            ankle = arr[:, :3] + quat_xyzw_to_matrix(arr[:, 3:]) @ np.array(
                [0.0, 0.0, g.ankle_to_sole])
            _refuse_beyond(plan, np.linalg.norm(ankle - hip, axis=1), leg,
                           f'the {side} foot', 'from its hip, beyond the leg length')
        if not plan.uses_hands:
            return
        arm = g.chest_to_shoulder + g.arm_reach
        chest = plan.waist[:, :3] + waist_rot @ np.array(g.chest_joint)
        for side, arr in (('left', plan.left_hand), ('right', plan.right_hand)):
            _refuse_beyond(plan, np.linalg.norm(arr[:, :3] - chest, axis=1), arm,
                           f'the {side} hand', "from the chest joint, beyond the arm's reach")

    def holds_its_end(self, now: float) -> bool:
        """Whether the running plan is over but still held: it ends with the hands pressing
        an object under the grip impedance (the pivot's pieces end holding the box still
        while the next is planned; a release ends with the impedance off and is over), so
        its last sample (hands tracked, grip impedance on, the CoM where it leans) stays the
        reference for up to ``end_hold_s``, until a replacement comes. Going idle instead
        would let go of the box: the arms would leave it to their posture, the CoM to the
        feet centre (seen: a piece planned in 6.7 s on a loaded machine came after its
        predecessor's 3 s hold had ended, and was refused 53 mm from the idle CoM)."""
        plan = self.plan
        if plan is None or now - self.plan_start <= plan.duration + 1e-9:
            return False
        return now - self.plan_start <= self._held_end(plan)

    def start_plan(self, plan: Plan, now: float, replace: bool = False,
                   replace_from: float = 0.0, checked: bool = False,
                   start_time: float = 0.0) -> str:
        """Accept a plan if it starts where the robot is and stays reachable
        (:meth:`check_plan`, skipped when ``checked``: it was run already).

        With ``replace`` a running plan is swapped for this one (a cancel or a re-plan): the
        new plan's first sample stands for time ``replace_from`` of the running plan. Is that
        time still ahead, the swap waits for it (a *scheduled* plan, exact to the tick, so
        that a run repeats bit for bit); has the running plan passed it, the new plan is
        entered where the running plan is now (the request took time to arrive). Either way
        it must match the running plan's references there. Without ``replace``, a
        ``start_time`` still ahead of ``now`` (simulated time) schedules the start; the
        robot stands meanwhile. A scheduled plan is dropped by an abort and by the next
        plan accepted; :meth:`start_time_of` says when a plan starts.

        Raises:
            PlanError: with the reason; nothing changes.
        """
        for name, value in (('replace_from', replace_from), ('start_time', start_time)):
            if not (math.isfinite(value) and value >= 0.0):
                raise PlanError(f'{name} must be a finite time >= 0 s, got {value}')
        if not checked:
            self.check_plan(plan)
        if self.scheduled is not None and not replace:
            raise PlanError(f'busy: plan {self.scheduled[0].task_id!r} is scheduled at '
                            f'{self.scheduled[1]:.3f} s')
        if self.mode == 'executing' and not replace:
            raise PlanError(f'busy executing plan {self.plan.task_id!r}')
        offset, at = 0.0, None
        if self.mode == 'executing':
            t_old = now - self.plan_start
            if replace_from > t_old + 1e-9 and not self.holds_its_end(now):
                end = self._held_end(self.plan)
                if replace_from > end + 1e-9:
                    raise PlanError(f'replace_from {replace_from:.3f} s is beyond the end of '
                                    f'the running plan ({end:.3f} s)')
                at, t_old = self.plan_start + replace_from, replace_from
            # a plan held at its end: the replacement starts from its beginning, which must
            # match that end (its own hold, like the running plan's, stands still)
            elif not self.holds_its_end(now):
                offset = max(0.0, t_old - replace_from)
            if offset > plan.duration:
                raise PlanError(f'the replacement ends {offset - plan.duration:.2f} s before '
                                f'where the running plan is')
            k = self.plan.sample(t_old)
            com_ref = self.plan.com[k]
            feet = {'l_sole': self.plan.left_foot[k, :3], 'r_sole': self.plan.right_foot[k, :3]}
        else:
            com_ref = self._idle_com()
            feet = {n: self.hold_frames[n].translation for n in ('l_sole', 'r_sole')}
            if start_time > now + 1e-9:
                at = start_time
        k0 = plan.sample(offset)
        d_com = float(np.linalg.norm(plan.com[k0][:2] - com_ref[:2]))
        if d_com > self.config.start_tolerance_com_m:
            where = (f' (its sample at {k0 * plan.dt:.2f} s against the running plan at '
                     f'{t_old:.2f} s)' if self.mode == 'executing' else '')
            raise PlanError(f'the plan starts with the CoM {d_com * 1000:.0f} mm from the '
                            f'current reference{where} (tolerance '
                            f'{self.config.start_tolerance_com_m * 1000:.0f} mm)')
        for name, arr in (('l_sole', plan.left_foot), ('r_sole', plan.right_foot)):
            d = float(np.linalg.norm(arr[k0, :3] - feet[name]))
            if d > self.config.start_tolerance_foot_m:
                raise PlanError(f'the plan starts with {name} {d * 1000:.0f} mm from where it '
                                f'is (tolerance {self.config.start_tolerance_foot_m * 1000:.0f}'
                                f' mm)')
        replaced = self.plan.task_id if self.mode == 'executing' else ''
        self.scheduled = None
        if at is not None:
            self.scheduled = (plan, at)
            return (f'scheduled {plan.task_id!r}: {plan.n} samples, {plan.duration:.2f} s, '
                    f'from {at:.3f} s' + (f' (replacing {replaced!r})' if replaced else ''))
        self._begin(plan, now - offset)
        return (f'executing {plan.task_id!r}: {plan.n} samples, {plan.duration:.2f} s'
                + (f' (replacing {replaced!r})' if replaced else ''))

    def _begin(self, plan: Plan, plan_start: float) -> None:
        """Make ``plan`` the running one, its first sample at ``plan_start``."""
        fresh = self.mode != 'executing'
        self.plan, self.plan_start, self.mode, self.reason = plan, plan_start, 'executing', ''
        if fresh:
            self.grip.reset()
            self.sideways.reset()

    def start_time_of(self, plan: Plan) -> float | None:
        """Simulated time [s] of ``plan``'s first sample: running or scheduled (else None)."""
        if self.scheduled is not None and self.scheduled[0] is plan:
            return self.scheduled[1]
        return self.plan_start if plan is self.plan else None

    def _held_end(self, plan: Plan) -> float:
        """Plan time [s] to which ``plan`` stays the reference: its duration, and
        ``end_hold_s`` more when it ends with the hands pressing an object."""
        holding = bool(plan.uses_hands and plan.hands_active[-1]
                       and plan.impedance_enabled.size and plan.impedance_enabled[-1])
        return plan.duration + (self.config.end_hold_s if holding else 0.0)

    def abort(self, reason: str) -> None:
        """Stop the plan and hold the current reference posture."""
        self.scheduled = None
        if self.mode == 'executing':
            self.mode = 'holding'
        self.reason = reason
        self._hold_reference()
        self.plan = None

    def _hold_reference(self) -> None:
        """Hold the feet and hands where the reference model has them now."""
        self.wbc.update_kinematics()
        self.hold_frames = {n: self.wbc.frame_pose(n)
                            for n in ('l_sole', 'r_sole', 'l_gripper', 'r_gripper')}

    # -- references -----------------------------------------------------------------------
    def _support_polygon(self, support: int, frames: dict) -> np.ndarray:
        """Convex hull of the soles in contact (support code: 0 both, 1 left, 2 right)."""
        # keyed by the soles in contact only: a swing foot's pose changes every tick
        key = (support, *(frames[n].homogeneous.tobytes() for n, code in (
            ('l_sole', SUPPORT_LEFT), ('r_sole', SUPPORT_RIGHT)) if support in (0, code)))
        if self._polygon_cache[0] == key:
            return self._polygon_cache[1]
        g = self.geometry
        pts = [sole_corners(frames[name].translation, frames[name].rotation, g.foot_front,
                            g.foot_back, g.foot_inner, g.foot_outer, left)
               for name, left, code in (('l_sole', True, SUPPORT_LEFT),
                                        ('r_sole', False, SUPPORT_RIGHT))
               if support in (0, code)]
        polygon = convex_hull(np.vstack(pts))
        self._polygon_cache = (key, polygon, polygon_centre(polygon))
        return polygon

    def _idle_com(self) -> np.ndarray:
        self._support_polygon(0, self.hold_frames)
        centre = self._polygon_cache[2]
        return np.array([centre[0], centre[1], self.com_height])

    def _targets(self, now: float) -> tuple[Targets, int, np.ndarray, str, float, dict]:
        """References of this tick, the support code, polygon, phase, progress, hand info."""
        hands: dict = {}
        if self.plan is None:
            polygon = self._support_polygon(0, self.hold_frames)
            targets = Targets(com=self._idle_com(),
                              com_velocity=np.zeros(3), frames=dict(self.hold_frames),
                              constrained=('l_sole', 'r_sole'), tracked=(),
                              posture=self.posture)
            return targets, 0, polygon, self.mode, 0.0, hands
        plan = self.plan
        k = plan.sample(now - self.plan_start)
        k1 = min(plan.n - 1, k + 1)
        frames = {'l_sole': pin.XYZQUATToSE3(plan.left_foot[k]),
                  'r_sole': pin.XYZQUATToSE3(plan.right_foot[k])}
        support = int(plan.support[k])
        constrained = {0: ('l_sole', 'r_sole'), SUPPORT_LEFT: ('l_sole',),
                       SUPPORT_RIGHT: ('r_sole',)}[support]
        tracked = tuple(n for n in ('l_sole', 'r_sole') if n not in constrained)
        if plan.uses_hands and plan.hands_active[k]:
            for side, arr in (('l', plan.left_hand), ('r', plan.right_hand)):
                frames[f'{side}_gripper'] = pin.XYZQUATToSE3(arr[k])
                hands[side] = k
            # tracked with a high weight rather than hard-constrained: the equality version
            # made OSQP fail (infeasible / max iterations) against the arm joint limits
            tracked = tracked + ('l_gripper', 'r_gripper')
        polygon = self._support_polygon(support, frames)
        waist = pin.XYZQUATToSE3(plan.waist[k])
        com_velocity = (plan.com[k1] - plan.com[k]) / plan.dt if k1 > k else np.zeros(3)
        velocities = {}
        if k1 > k:
            twists = self._sample_twists()
            for name in ('l_sole', 'r_sole') + (('l_gripper', 'r_gripper') if hands else ()):
                velocities[name] = twists[name][k]
        targets = Targets(com=plan.com[k].copy(), com_velocity=com_velocity, frames=frames,
                          constrained=constrained, tracked=tracked,
                          waist_rotation=waist.rotation, posture=self._posture_at(plan, k),
                          posture_velocity=self._posture_rate(plan, k, k1),
                          frame_velocities=velocities)
        phase = plan.phase[k] if plan.phase else 'executing'
        return targets, support, polygon, phase, k / max(1, plan.n - 1), hands

    def _sample_twists(self) -> dict[str, np.ndarray]:
        """Each limb's feed-forward twist (linear, angular; world) from sample k to k + 1 of
        the plan, rows 0 to n - 2 [m/s, rad/s]: computed for the whole plan at its first
        tick (per tick, the poses' conversions and logarithms took 15 us)."""
        plan, twists = self._twists_plan
        if plan is not self.plan:
            plan = self.plan
            limbs = {'l_sole': plan.left_foot, 'r_sole': plan.right_foot}
            if plan.uses_hands:
                limbs.update(l_gripper=plan.left_hand, r_gripper=plan.right_hand)
            twists = {name: np.hstack((np.diff(arr[:, :3], axis=0), rotation_vectors_between(
                arr[:-1, 3:], arr[1:, 3:]))) / plan.dt for name, arr in limbs.items()}
            self._twists_plan = (plan, twists)
        return twists

    def _posture_at(self, plan: Plan, k: int) -> np.ndarray:
        """The posture reference of sample k: half-sitting, with the joints the plan names
        at the plan's angles."""
        if not plan.posture_joints:
            return self.posture
        posture = self.posture.copy()
        posture[self._posture_index(plan)] = plan.posture[k]
        return posture

    def _posture_index(self, plan: Plan) -> list[int]:
        """Where the plan's posture joints sit in JOINT_NAMES (looked up once per set)."""
        joints = tuple(plan.posture_joints)
        if joints not in self._posture_indices:
            self._posture_indices[joints] = [JOINT_NAMES.index(j) for j in joints]
        return self._posture_indices[joints]

    def _posture_rate(self, plan: Plan, k: int, k1: int) -> np.ndarray | None:
        """The posture reference's rate at sample k (zeros for the joints the plan does not
        name; None when it names none): fed forward, the arms do not lag the plan (a lag
        moves the CoM, and the waist with it, off the plan's)."""
        if not plan.posture_joints:
            return None
        rate = np.zeros(len(self.posture))
        if k1 > k:
            rate[self._posture_index(plan)] = (
                plan.posture[k1] - plan.posture[k]) / plan.dt
        return rate

    # -- one tick -------------------------------------------------------------------------
    def measured_configuration(self, joints, base_position, base_quat_xyzw) -> np.ndarray:
        """Pinocchio q of the measured state."""
        return configuration(self.model, joints, base_position, base_quat_xyzw)

    def _hand_forces(self, q_meas: np.ndarray, wrenches: dict) -> tuple[np.ndarray, np.ndarray,
                                                                          np.ndarray]:
        """Object forces on the robot at each gripper (world), their points, normal forces.

        Needs ``framesForwardKinematics`` of ``data_meas`` at ``q_meas`` (done in :meth:`tick`).
        """
        points, forces, normal = [], [], []
        for side, sign in (('l', 1.0), ('r', -1.0)):
            hand_id, grip_id = self._hand_frame_ids[side]
            hand, grip = self.data_meas.oMf[hand_id], self.data_meas.oMf[grip_id]
            sensor = np.asarray(wrenches.get(f'{side}_wrist', NO_FORCE), float)
            # sensor: what the hand side exerts on the arm = object force + hand weight
            world = hand.rotation @ sensor + np.array([0.0, 0.0, self.hand_mass[side] * GRAVITY])
            forces.append(world)
            points.append(grip.translation)
            normal.append(sign * sensor[1])  # outward push of the object = pressing force
        return np.array(points), np.array(forces), np.array(normal)

    def _gravity_offsets(self, constrained: tuple[str, ...],
                         ramp_now: float | None = None) -> np.ndarray:
        """Static joint torques of the reference posture / kp, feet carrying the weight."""
        model, data, q = self.model, self.wbc.data, self.wbc.q
        g = pin.computeGeneralizedGravity(model, data, q)
        feet = [n for n in constrained if n.endswith('sole')]
        J = np.concatenate([self.wbc.frame_jacobian(n) for n in feet])
        base = J[:, :6]
        # contact wrenches balancing gravity, shared between the feet by where the CoM is
        # (weighted least norm): a foot that has just landed carries nothing yet
        shares = self._load_shares(feet, ramp_now)
        w_inv = np.repeat(shares, 6)
        weighted = w_inv[:, None] * base
        # LAPACK's gesv as np.linalg.solve calls it, without numpy's per-call checks
        f = weighted @ lapack.dgesv(base.T @ weighted, g[:6])[2]
        tau = g - J.T @ f
        return tau[self.wbc.v_index] / self.config.servo_kp

    def _load_shares(self, feet: list[str], now: float | None = None) -> np.ndarray:
        """Part of the weight on each foot from the reference CoM between the soles; in a
        step (``now`` given, :meth:`_in_step`) a foot landed t s ago carries at most
        t / ``landing_share_ramp_s`` of the weight (5 % at least), the other the rest."""
        if len(feet) == 1:
            return np.ones(1)
        # plain floats: numpy's per-call overhead on these 2-vectors cost 20 us a tick
        ax, ay = self.wbc.frame_pose(feet[0]).translation[:2].tolist()
        bx, by = self.wbc.frame_pose(feet[1]).translation[:2].tolist()
        cx, cy = self.wbc.data.com[0][:2].tolist()
        dx, dy = bx - ax, by - ay
        t = min(max(((cx - ax) * dx + (cy - ay) * dy) / max(dx * dx + dy * dy, 1e-9), 0.05),
                0.95)
        shares = [1.0 - t, t]
        if now is not None:
            ramp = self.config.landing_share_ramp_s
            shares = [min(share, min(1.0, max(0.05, (now - self._landed_at[f]) / ramp)))
                      for share, f in zip(shares, feet)]
            total = shares[0] + shares[1]
            shares = [share / total for share in shares]
        return np.array(shares)

    def _in_step(self, hands: dict) -> bool:
        """Whether this tick's sample is part of a step with the hands on an object: single
        support, or double support within ``stepping_window_s`` of it, grip on."""
        if not self._grip_on(hands):
            return False
        plan, mask = self._stepping_plan
        if plan is not self.plan:
            # once per plan: any single-support sample within the window of each sample
            n = self.plan.n
            window = int(round(self.config.stepping_window_s / self.plan.dt))
            count = np.concatenate([[0], np.cumsum(self.plan.support != 0)])
            k = np.arange(n)
            mask = count[np.minimum(n, k + window + 1)] > count[np.maximum(0, k - window)]
            self._stepping_plan = (self.plan, mask)
        return bool(mask[hands['l']])

    def _foot_force_difference(self, feet: list[str], wrenches: dict,
                               ramp_now: float | None) -> None:
        """Integrate the left-minus-right foot height offset from the measured load
        difference against the feed-forward's shares (both feet down, in a step: ``ramp_now``
        is this tick's time then, else None); it leaks back to zero otherwise."""
        cfg = self.config
        dt = cfg.gains.dt
        d = self.foot_height_difference
        if ramp_now is not None and len(feet) == 2:
            fz = {f: float(wrenches.get(f'{f[0]}_ankle', NO_FORCE)[2]) for f in feet}
            share = dict(zip(feet, self._load_shares(feet, ramp_now)))
            error = (fz['l_sole'] - fz['r_sole']) - (share['l_sole'] - share['r_sole']) * (
                fz['l_sole'] + fz['r_sole'])
            d += dt * cfg.foot_force_gain * error
        d -= dt * d / cfg.foot_force_leak_s
        limit = cfg.max_foot_height_difference_m
        self.foot_height_difference = float(min(max(d, -limit), limit))   # (np.clip's bits)

    def _grip_on(self, hands: dict) -> bool:
        """Whether this tick's plan sample holds both hands under impedance control."""
        if len(hands) < 2 or self.plan is None or not self.plan.impedance_enabled.size:
            return False
        return bool(self.plan.impedance_enabled[hands['l']])

    def _inward(self, frame: pin.SE3, side: str) -> np.ndarray:
        """Inward grasp normal of a gripper frame (world): -y of the left, +y of the right."""
        y_axis = frame.rotation[:, 1]
        return -y_axis if side == 'l' else y_axis.copy()

    def _face_axes(self, left_gripper: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
        """Two unit vectors along the grasped side faces: horizontal (forward for the
        robot: the vertical crossed with the left palm's inward normal) and vertical."""
        up = np.array([0.0, 0.0, 1.0])
        n = self._inward(left_gripper, 'l')
        t = np.array([-n[1], n[0], 0.0])     # up x n (np.cross took 0.14 ms a tick)
        return t / max(vector_norm(t), 1e-9), up

    def _com_feedback_update(self, stepping: bool, error: np.ndarray) -> None:
        """In a step with the hands on an object, low-pass ``com_feedback`` times the
        measured CoM error (reference minus measured, xy) into the reference offset;
        elsewhere let the offset fade (see :class:`ControllerConfig`)."""
        cfg = self.config
        if stepping:
            limit = cfg.max_com_feedback_m
            wanted = np.clip(cfg.com_feedback * error, -limit, limit)
            self.com_feedback = self.com_feedback + cfg.com_feedback_filter * (
                wanted - self.com_feedback)
        else:
            self.com_feedback = self.com_feedback * (1.0 - cfg.com_feedback_fade)

    def _landed_early(self, name: str, targets: Targets, stepping: bool,
                      wrenches: dict) -> bool:
        """Whether swing foot ``name`` is on the floor while its plan still lowers it, in a
        step with the hands on an object (its ankle reads more than ``touchdown_force_n``)."""
        velocity = targets.frame_velocities.get(name)
        return bool(stepping and name in targets.tracked and velocity is not None
                    and velocity[2] < 0.0
                    and float(wrenches.get(f'{name[0]}_ankle', NO_FORCE)[2])
                    > self.config.touchdown_force_n)

    def _balance_filter(self, support: int, stepping: bool, gap: np.ndarray) -> np.ndarray:
        """Low-pass factors (x, y) per tick of the balancing point's CoM shift, for the
        ``gap`` (2,) between the shift and what the hand forces ask for [m]: on both feet
        outside a step, a gap beyond ``balance_catch_up_m`` raises them towards the fast
        factors, fully at twice that gap (small gaps keep the slow, stable ones)."""
        cfg = self.config
        a = (cfg.balance_filter_stepping if stepping else cfg.balance_filter,
             cfg.balance_filter_lateral if support == 0 else cfg.balance_filter)
        if support != 0 or stepping:
            return np.array(a)
        # in floats (numpy's per-call overhead on 2-vectors, 5 us a tick), the same bits
        return np.array([slow + min(max(abs(g) / cfg.balance_catch_up_m - 1.0, 0.0), 1.0) * (
            fast - slow) for slow, fast, g in zip(a, (
                cfg.balance_filter_fast, cfg.balance_filter_lateral_fast), gap.tolist())])

    def _limit_impedance(self, hands: dict) -> None:
        """Keep x_H within reach of where the reference hands really got (anti-windup)."""
        if not self._grip_on(hands):
            return
        self.wbc.update_kinematics()
        achieved = []
        for side, arr in (('l', self.plan.left_hand), ('r', self.plan.right_hand)):
            planned = pin.XYZQUATToSE3(arr[hands[side]])
            achieved.append(float(self._inward(planned, side) @ (
                self.wbc.frame_pose(f'{side}_gripper').translation - planned.translation)))
        self.grip.limit_to(0.5 * (achieved[0] + achieved[1]))
        if self.config.sideways_compliance:
            self.sideways.limit_to(0.5 * (achieved[0] - achieved[1]))

    def prepare_next(self) -> None:
        """What the next tick can compute before its state arrives (the whole-body QP's
        matrices, :meth:`WholeBodyController.prepare`): call it once the command is out."""
        self.wbc.prepare()

    def tick(self, now: float, q_meas: np.ndarray, wrenches: dict) -> TickOutput:
        """One control period: returns the joint commands (JOINT_NAMES order). The same
        commands to the bit whether or not :meth:`prepare_next` ran after the last tick."""
        event = ''
        if self.scheduled is not None and now >= self.scheduled[1] - 1e-9:
            plan, at = self.scheduled
            self.scheduled = None
            self._begin(plan, at)
            event = f'plan {plan.task_id!r} started as scheduled at {at:.3f} s'
        if (self.plan is not None and now - self.plan_start > self.plan.duration + 1e-9
                and not self.holds_its_end(now)):
            event = f'plan {self.plan.task_id!r} finished'
            self._hold_reference()
            self.plan, self.mode = None, 'idle'
        targets, support, polygon, phase, progress, hands = self._targets(now)
        stepping = self._in_step(hands)
        for foot in targets.constrained:
            if foot.endswith('sole') and foot not in self._constrained:
                self._landed_at[foot] = now
        self._constrained = tuple(targets.constrained)
        ramp_now = now if stepping else None   # a landed foot's share ramps in (in a step)
        pin.framesForwardKinematics(self.model, self.data_meas, q_meas)  # measured frames
        use_hands = bool(hands)
        if use_hands:
            points, forces, normal = self._hand_forces(q_meas, wrenches)
        else:
            points, forces, normal = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2)
        # the balancing point uses the averaged hand forces, like the impedance (paper: the
        # sensor is noisy, 20 samples at 5 ms are averaged)
        raw_forces = forces
        forces = self._forces.mean_with(forces)
        # static balancing point: shift the CoM reference so that the balancing point sits
        # where the plan puts the CoM (the support centre, or where the plan leans)
        pin.centerOfMass(self.model, self.data_meas, pin.KinematicLevel.POSITION, False)
        com_meas = self.data_meas.com[0].copy()
        mass = self.wbc.mass
        hp, hf = (points, forces) if use_hands else (np.zeros((0, 3)), np.zeros((0, 3)))
        sbp = static_balancing_point(mass, com_meas, hp, hf)
        targets.com = targets.com.copy()
        sbp_reference = targets.com[:2].copy()
        previous_shift = self.balance_shift
        if use_hands and self.config.static_balancing:
            wanted = np.clip(com_for_balancing_point(mass, sbp_reference, hp, hf)
                             - sbp_reference, -self.config.max_balance_shift_m,
                             self.config.max_balance_shift_m)
            a = self._balance_filter(support, stepping, wanted - self.balance_shift)
            self.balance_shift = (1 - a) * self.balance_shift + a * wanted
        else:
            a = self._balance_filter(support, stepping, np.zeros(2))
            self.balance_shift = (1 - a) * self.balance_shift
        # the shifted reference and its rate: without the rate the CoM trails the shift
        targets.com[:2] += self.balance_shift
        self._com_feedback_update(stepping, targets.com[:2] - com_meas[:2])
        targets.com[:2] += self.com_feedback
        targets.com_velocity = targets.com_velocity.copy()
        targets.com_velocity[:2] += (self.balance_shift - previous_shift) / self.config.gains.dt
        # grip impedance (eq. 4) on the internal force: x_H inward on both palms
        if self._grip_on(hands):
            k = hands['l']
            self.grip.desired_force = float(self.plan.impedance_force[k])
            self.grip.mass = float(self.plan.impedance_mass[k])
            self.grip.damping = float(self.plan.impedance_damping[k])
            offset = self.grip.update(0.5 * float(normal[0] + normal[1]))
            sideways = self.sideways.update(0.5 * float(normal[0] - normal[1])) \
                if self.config.sideways_compliance else 0.0
            # along the faces: the object's push on the palms moves them with it; outside a
            # step the springs bring them back to the plan
            along = np.zeros(3)
            for axis, impedance in zip(self._face_axes(targets.frames['l_gripper']),
                                       self.along_faces):
                if stepping and not self._was_stepping:   # the push the step starts with
                    impedance.desired_force = -float(axis @ forces.sum(axis=0))
                push = -float(axis @ raw_forces.sum(axis=0))
                along += axis * impedance.update(push if stepping else impedance.desired_force)
            for side, sign in (('l', 1.0), ('r', -1.0)):
                frame = targets.frames[f'{side}_gripper']
                targets.frames[f'{side}_gripper'] = pin.SE3(
                    frame.rotation,
                    frame.translation + (offset + sign * sideways) * self._inward(frame, side)
                    + along)
        else:
            self.grip.reset()
            self.sideways.reset()
            for impedance in self.along_faces:
                impedance.reset()
        # swing feet: integrate the measured position error into the reference target. A
        # landed foot keeps the horizontal part until it carries weight: dropped at the
        # touch-down, it pulled the barely loaded foot back along the floor (2.5-3.9 mm
        # towards a stepped-over box). Kept on while loaded, the feet's corrections summed
        # over the steps and the straddle's legs could not reach (the QP failed). Kept
        # vertically too, the robot fell in the pivot's first steps. Not while the hands
        # hold an object: the model foot's offset from the real one then shows up at the
        # palms (the pivot's balancing point in the steps: 17.7 mm against 14.1-14.3 mm).
        feet = [n for n in targets.constrained if n.endswith('sole')]
        self._foot_force_difference(feet, wrenches, ramp_now)
        for name in ('l_sole', 'r_sole'):
            if name in feet and self.foot_height_difference:
                frame = targets.frames[name]
                half = 0.5 * self.foot_height_difference * (1.0 if name == 'l_sole' else -1.0)
                targets.frames[name] = pin.SE3(frame.rotation,
                                               frame.translation + np.array([0.0, 0.0, half]))
            landed_early = self._landed_early(name, targets, stepping, wrenches)
            if name in targets.tracked:
                if not landed_early:                  # else kept as at the touch-down
                    measured = self.data_meas.oMf[self.wbc.frame_ids[name]].translation
                    error = targets.frames[name].translation - measured
                    c = self.swing_correction[name] + self.config.swing_feedback * error
                    limit = self.config.max_swing_correction_m
                    self.swing_correction[name] = np.clip(c, -limit, limit)
            elif self.plan is not None and not use_hands:
                load = abs(float(wrenches.get(f'{name[0]}_ankle', NO_FORCE)[2])) / (
                    self.wbc.mass * GRAVITY)
                keep = 1.0 - self.config.landed_correction_decay * min(1.0, load)
                self.swing_correction[name] = self.swing_correction[name] * np.array(
                    [keep, keep, 0.0])
            else:   # idle (the held poses are the reference model's, correction
                    # included) or the hands hold an object: dropped
                self.swing_correction[name] = np.zeros(3)
            frame = targets.frames[name]
            position = frame.translation + self.swing_correction[name]
            if landed_early:                          # no lower than at the touch-down
                position[2] = max(position[2], self._touched_z.setdefault(
                    name, float(position[2])))
                targets.frame_velocities[name] = targets.frame_velocities[name] * np.array(
                    [1.0, 1.0, 0.0, 1.0, 1.0, 1.0])
            elif name not in targets.tracked:
                self._touched_z.pop(name, None)
            targets.frames[name] = pin.SE3(frame.rotation, position)
        self._was_stepping = stepping
        qp = self.wbc.step(targets)
        self._limit_impedance(hands)
        margin = polygon_margin(com_meas[:2], polygon)
        if not qp.ok:
            self.abort(f'QP failed ({qp.status}) at t = {now:.3f} s')
            event = self.reason
        elif self.mode == 'executing' and margin < -self.config.com_abort_margin_m:
            self.abort(f'CoM left the support polygon by {-margin * 1000:.0f} mm at '
                       f't = {now:.3f} s')
            event = self.reason
        command = self.wbc.joint_positions()
        # servo damping lag: tau = kp (cmd - q) - kv qdot, so lead the command by kv/kp qdot_ref
        command = command + self.config.servo_kv / self.config.servo_kp * \
            self.wbc.v[self.wbc.v_index]
        if self.config.gravity_feedforward:
            # filtered: the load moves between the feet gradually, not when the plan's
            # support flag switches
            a = self.config.feedforward_filter
            self.gravity_offset = (1 - a) * self.gravity_offset + a * self._gravity_offsets(
                targets.constrained, ramp_now)
            command = command + self.gravity_offset
        return TickOutput(command=command, qp=qp, com=com_meas, com_reference=targets.com,
                          balancing_point=sbp, balancing_point_reference=sbp_reference,
                          balance_shift=self.balance_shift.copy(), support_polygon=polygon,
                          com_margin=margin,
                          hand_forces=normal, task_errors=dict(self.wbc.last_errors),
                          phase=phase, progress=progress, event=event)

