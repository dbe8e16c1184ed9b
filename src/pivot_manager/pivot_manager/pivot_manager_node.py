"""Node ``pivot_manager``: ``/pivot/request`` pivots the box in front of the robot (paper §IV).

A request (zeros mean the paper's values) is checked against the perceived box
(``/scene/object``, the box centre pose; its size comes from the ``object_*`` parameters) and
the robot's state, planned open loop for its numbers (``dry_run`` answers them without
moving), then executed piece by piece through ``/wbc/execute``: the grasp (reach, approach,
squeeze), one piece per sequence, each planned on the box *as measured* when the previous
piece holds it still (so slip and lag do not accumulate), the robot motion phase when the box
has moved more than D, and the release. Each next piece replaces the running one inside its
final ``hold`` (``replace`` + ``replace_from``). ``/task/status`` follows the phases.

Runs repeat bit for bit when nothing depends on the wall clock: a request's ``start_time``
(simulated time) fixes when the robot starts, its start state and the box are the sim's
messages stamped :data:`START_LEAD_S` before it; each next piece is planned on the box
stamped :data:`BOX_AT_S` into the running piece's hold and takes over exactly
:data:`TAKEOVER_S` into it. Whatever comes too late for that (a loaded machine) falls back
to the newest message and the controller's present time, and the log says so.

``/pivot/cancel`` lets the current sequence finish (the box flat on the floor), then releases
the box and ends in a balanced stance; the task ends CANCELED. The ``/pivot`` action
(``hrp2_interfaces/action/Pivot``) runs the same task with feedback and a result that holds
the box's displacement measured on ``/scene/object`` (:mod:`hrp2_tasks.task_action`).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import time

import numpy as np
from geometry_msgs.msg import Point, Pose2D, PoseStamped
from hrp2_interfaces.action import Pivot as PivotAction
from hrp2_interfaces.msg import TaskStatus, WbcState
from hrp2_interfaces.srv import ExecutePlan, RequestPivot
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.node_main import NO_SIM_TIME, run_node, service_guard
from hrp2_description.parameters import Param, declare
from hrp2_description.quaternion import quat_xyzw_to_matrix
from hrp2_description.robot_model import configuration, load_pinocchio_model
from hrp2_description.world_constants import CONTROL_PERIOD_S
from hrp2_tasks.plan import plan_to_msg
from hrp2_tasks.side_client import SideClient, SideClientError, TaskSamples, execute_probe
from hrp2_tasks.start_state import start_state_from_configuration
from hrp2_tasks.stamps import header_seconds, seconds_to_stamp
from hrp2_tasks.task_action import TaskAction
from hrp2_tasks.task_tracker import FAILED, TaskTracker
from pivot_manager.pivot_geometry import Box, displacement
from pivot_manager.pivot_plan import PivotError, PivotParameters, PivotPlanner, hold_start

NEXT_PIECE_LEAD_S = 0.3  # the next piece's box is awaited from this long before the running
                         # piece's final hold on [s]: the box stamped BOX_AT_S into it must
                         # not have gone out before the subscription matched, and the
                         # controller's state is sampled at 20 Hz of wall time (from 0.2 s
                         # into the hold, 0.1-0.23 s of simulated time were left at 0.3 wall
                         # s per simulated s, and a loaded clean clone came 0.23 s late)
BOX_AT_S = 0.5          # ... planned on the box pose stamped this long into the hold [s]
TAKEOVER_S = 2.0        # ... and takes over this long into the hold [s] (the hold lasts 3 s)
START_LEAD_S = 3.0      # a task's start state and box: stamped this long before its start [s]
MAX_START_AHEAD_S = 60.0   # a request's start_time at most this far ahead of the sim [s]


PARAMETERS = (
    Param('object_width', 0.35, 'the box to pivot: size along y (between the hands)', 'm',
          0.05, 1.0),
    Param('object_depth', 0.20, 'the box to pivot: size along x', 'm', 0.05, 1.0),
    Param('object_height', 1.20, 'the box to pivot: height', 'm', 0.1, 2.0),
)


class PivotManagerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__('pivot_manager', parameter_overrides=NO_SIM_TIME)
        v = declare(self, PARAMETERS)
        self.box_size = (v['object_width'], v['object_depth'], v['object_height'])
        self.planner = PivotPlanner()
        self.model = load_pinocchio_model()
        self.tracker = TaskTracker('pivot')
        self._ids = itertools.count(1)
        self._task: dict | None = None   # the running task's pieces and builder state
        self._not_repeating = False      # the request's run depends on wall time (said)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        # /wbc/state and /clock come at 200 Hz and are sampled at 20 Hz; /scene/object (200 Hz
        # too) is read only when a request or the next piece needs the box
        self.pub_status = self.create_publisher(TaskStatus, '/task/status', 10)
        self.sampled = TaskSamples(self, 'pivot_manager_sampled', self.tracker, self._on_wbc,
                                   self._failed)
        self.pub_markers = self.create_publisher(MarkerArray, '/visualization/pivot_plan',
                                                 latched)
        self.pub_summary = self.create_publisher(String, '/pivot/plan_summary', latched)
        self.create_service(RequestPivot, '/pivot/request', service_guard(
            self.get_logger(), '/pivot/request', self.request))
        self.create_service(Trigger, '/pivot/cancel', service_guard(
            self.get_logger(), '/pivot/cancel', self.cancel))
        self.side = SideClient('pivot_manager_client')
        self.cli_execute = self.side.client(ExecutePlan, '/wbc/execute', execute_probe())
        self._action_box0: Box | None = None     # the box when the action's goal started
        self.action = TaskAction(self, PivotAction, '/pivot', self._start_goal,
                                 self._cancel_goal, self._finish_goal)

    # -- inputs ---------------------------------------------------------------------------
    BOX = {'box': (PoseStamped, '/scene/object')}
    ROBOT = {'joints': (JointState, '/joint_states'), 'odom': (Odometry, '/odom')}

    def _read(self, topics: dict, at: float | None, what: str) -> dict:
        """The messages stamped ``at`` (simulated time [s]; the same in every run) if that
        is still to come, else the newest ones (said in the log)."""
        if at is not None:
            now = self.sampled.sim_time()
            if at >= now:
                # the sim runs at 0.3-1 wall second per simulated second here
                timeout = 10.0 + 2.0 * (at - now)
                got = self.side.at_stamp(topics, at, timeout_s=timeout)
                if len(got) < len(topics):
                    missing = ', '.join(t for key, (_, t) in topics.items() if key not in got)
                    raise PivotError(f'no {missing} message stamped {at:.3f} s or later came '
                                     f'within {timeout:.0f} s (the sim was at {now:.3f} s)')
                stamps = ', '.join(f'{key} {header_seconds(m):.3f} s' for key, m in got.items())
                # the sim stamps every tick: a first message more than a tick past ``at`` means
                # the one stamped ``at`` went out before the subscription was matched
                missed = [key for key, m in got.items()
                          if header_seconds(m) > at + 0.5 * CONTROL_PERIOD_S]
                if missed:
                    self._not_repeatable(f'{what} as at {at:.3f} s was wanted, the first to '
                                         f'come was {stamps}')
                else:
                    self.get_logger().info(f'{what} as at {at:.3f} s (the sim at {now:.3f} '
                                           f's): {stamps}')
                return got
            self._not_repeatable(f'{what} as at {at:.3f} s was wanted, the sim is at '
                                 f'{now:.3f} s already: the newest is taken')
        return self.side.latest(topics, timeout_s=1.0)

    def _not_repeatable(self, why: str) -> None:
        """Log ``why`` the run now depends on wall time, and note it for the answer."""
        self._not_repeating = True
        self.get_logger().warning(f'{why} (this run will not repeat bit for bit)')

    def _box(self, got: dict) -> Box:
        """The perceived box: its size from parameters, its pose from ``got['box']`` (a
        /scene/object message)."""
        msg = got.get('box')
        if msg is None:
            raise PivotError('no box is perceived on /scene/object (is the sim in the pivot '
                             'scenario?)')
        p, o = msg.pose.position, msg.pose.orientation
        width, depth, height = self.box_size
        return Box(width, depth, height, quat_xyzw_to_matrix([o.x, o.y, o.z, o.w]),
                   np.array([p.x, p.y, p.z]))

    def _start_state(self, got: dict):
        """The robot's state from ``got['joints']`` and ``got['odom']``."""
        if 'joints' not in got or 'odom' not in got:
            raise PivotError('no /joint_states or /odom received yet')
        js, od = got['joints'], got['odom']
        index = {n: i for i, n in enumerate(js.name)}
        joints = np.array([js.position[index[n]] for n in JOINT_NAMES])
        p, o = od.pose.pose.position, od.pose.pose.orientation
        q = configuration(self.model, joints, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        return start_state_from_configuration(q)

    def _on_wbc(self, msg: WbcState) -> None:
        task = self._task
        if task is not None and msg.task_id == task['plan'].task_id \
                and task['sequences_left'] >= 0:     # (none after the release)
            piece_time = msg.plan_progress * task['plan'].duration
            if piece_time >= hold_start(task['plan']) - NEXT_PIECE_LEAD_S:
                self._next_piece()
        if task is not None:
            done = task['done_s'] + msg.plan_progress * task['plan'].duration
            progress = min(1.0, done / max(task['total_s'], 1e-9))
        else:
            progress = msg.plan_progress
        status = self.tracker.observe(msg.task_id, msg.phase, progress, header_seconds(msg))
        if status is not None:
            self._publish(status)
            if not self.tracker.running:
                self._task = None

    def _failed(self, status) -> None:
        """The task failed on its own (its controller or sim went silent)."""
        self._publish(status)
        self._task = None

    def _publish(self, status) -> None:
        msg = TaskStatus(task_id=status.task_id, task='pivot', state=status.state,
                         phase=status.phase, progress=float(status.progress),
                         message=status.message)
        msg.header.stamp = seconds_to_stamp(self.sampled.sim_time())
        self.pub_status.publish(msg)
        self.action.update(status)

    # -- the /pivot action (the same task as /pivot/request) ---------------------------------
    def _start_goal(self, goal) -> tuple[bool, str, str, dict]:
        request = RequestPivot.Request(
            sequences=goal.sequences, rotation_angle=goal.rotation_angle,
            inclination_angle=goal.inclination_angle, axis_angle=goal.axis_angle,
            step_trigger_distance=goal.step_trigger_distance, grasp_height=goal.grasp_height,
            grasp_force=goal.grasp_force, start_time=goal.start_time)
        try:
            self._action_box0 = self._box(self._read(self.BOX, None, 'the box'))
        except PivotError as exc:
            return False, str(exc), '', {}
        r = self.request(request, RequestPivot.Response())
        return r.accepted, r.message, r.task_id, {
            'predicted_displacement': r.predicted_displacement, 'duration': r.duration}

    def _cancel_goal(self) -> tuple[bool, str]:
        r = self.cancel(Trigger.Request(), Trigger.Response())
        return r.success, r.message

    def _finish_goal(self, status) -> dict:
        """The box's measured displacement from the goal's start to its end."""
        try:
            moved = displacement(self._action_box0, self._box(self._read(self.BOX, None,
                                                                           'the box')))
        except PivotError:
            return {}
        return {'object_displacement': Pose2D(x=moved['x'], y=moved['y'], theta=moved['yaw'])}

    # -- execution ------------------------------------------------------------------------
    def _execute(self, plan, replace_from: float | None = None, start_time: float = 0.0):
        """Send a plan (replacing the running piece at ``replace_from`` when given, else
        starting at ``start_time``)."""
        request = ExecutePlan.Request(plan=plan_to_msg(plan), start_time=float(start_time))
        if replace_from is not None:
            request.replace, request.replace_from = True, float(replace_from)
        return self.side.call(self.cli_execute, request, 10.0)

    def _next_piece(self) -> None:
        """The running piece holds the box still: plan and send what comes next."""
        t0 = time.monotonic()
        task = self._task
        running = task['plan']
        task['done_s'] += hold_start(running)
        builder = task['builder']
        before = copy.deepcopy(builder)   # to wind down from the running piece on a failure
        try:
            if task['sequences_left'] > 0 and not self.tracker.canceling:
                box = self._box(self._read(self.BOX, task['start_s'] + hold_start(running)
                                           + BOX_AT_S, 'the box'))
                piece = self.planner.sequence(builder, box,
                                              f'{task["id"]}-seq{builder.sequences_done + 1}')
                task['sequences_left'] -= 1
            else:
                piece = self.planner.finish(builder, f'{task["id"]}-release')
                task['sequences_left'] = -1
            answer = self._execute(piece, self._takeover_time(running))
        except (PivotError, SideClientError) as exc:
            answer = None
            reason = str(exc)
        else:
            reason = answer.message
        if answer is None or not answer.accepted:
            self.get_logger().error(f'pivot failed: {reason}')
            task['builder'] = before
            if task['sequences_left'] >= 0 and self._wind_down(task, running, reason):
                return
            self._task = None
            self._publish(self.tracker.finish(FAILED, f'next piece refused: {reason}'))
            return
        if not answer.message.startswith('scheduled'):
            self._not_repeatable(f'{piece.task_id} came after its takeover point in '
                                 f'{running.task_id} (planned in {time.monotonic() - t0:.2f} '
                                 f's): entered where that was')
        task['plan'], task['start_s'] = piece, answer.start_time
        self.tracker.follow(piece.task_id)
        self.get_logger().info(f'{piece.task_id}: {piece.duration:.1f} s, planned and sent in '
                               f'{time.monotonic() - t0:.2f} s')

    @staticmethod
    def _takeover_time(running) -> float:
        """Where in the running piece the next one takes over (``replace_from``):
        :data:`TAKEOVER_S` into its final hold, where the references stand still. The
        controller waits for it if the next piece came in time, which makes the handover
        exact; a piece that comes later (planned in 6.7 s on a loaded machine, seen) is
        entered where the running one is then, its lead-in from the start once the hold is
        over."""
        return hold_start(running) + TAKEOVER_S

    def _wind_down(self, task: dict, running, reason: str) -> bool:
        """After a failed sequence piece: release the box where it stands and end in a
        balanced stance (the task then ends FAILED with ``reason``). True if it was sent."""
        try:
            piece = self.planner.finish(task['builder'], f'{task["id"]}-release')
            answer = self._execute(piece, self._takeover_time(running))
        except (PivotError, SideClientError):
            return False
        if not answer.accepted:
            return False
        task['plan'], task['sequences_left'], task['start_s'] = piece, -1, answer.start_time
        self.tracker.follow(piece.task_id, failure=f'next piece refused: {reason}; the box was '
                                                   f'released')
        return True

    # -- services -------------------------------------------------------------------------
    def request(self, request: RequestPivot.Request,
                response: RequestPivot.Response) -> RequestPivot.Response:
        """Plan (and unless dry_run, start) a pivot; see the module docstring."""
        response.accepted = False
        task_id = f'pivot-{next(self._ids)}'
        try:
            if self.tracker.running:
                raise PivotError(self.tracker.busy_message())
            params = PivotParameters.from_request(
                request.sequences, request.rotation_angle, request.inclination_angle,
                request.axis_angle, request.step_trigger_distance, request.grasp_height,
                request.grasp_force)
            start_time = self._checked_start_time(request.start_time)
            self._not_repeating = False   # set by what makes this run depend on wall time
            got = self._read({**self.BOX, **self.ROBOT}, None, 'the box and the robot')
            box, start = self._box(got), self._start_state(got)
            whole = self.planner.plan(box, start, params, task_id)   # refuses bad requests
            if start_time and not request.dry_run:
                # planned again on the sim's messages at a fixed stamp: what repeats
                got = self._read({**self.BOX, **self.ROBOT}, start_time - START_LEAD_S,
                                 'the box and the robot')
                box, start = self._box(got), self._start_state(got)
                whole = self.planner.plan(box, start, params, task_id)
        except PivotError as exc:
            response.message = str(exc)
            self.get_logger().warning(f'pivot refused: {exc}')
            return response
        d = whole.predicted_displacement
        response.task_id = task_id
        response.predicted_displacement = d['x']
        response.duration = whole.plan.duration
        summary = (f'{params.sequences} sequences of {math.degrees(params.rotation):.1f} deg, '
                   f'predicted displacement x {d["x"] * 1000:.0f} mm, y {d["y"] * 1000:.0f} mm, '
                   f'yaw {math.degrees(d["yaw"]):.1f} deg; {len(whole.steps)} robot motion '
                   f'phases; {whole.plan.duration:.1f} s')
        self._publish_markers(whole)
        self.pub_summary.publish(String(data=json.dumps(
            {'dry_run': bool(request.dry_run), 'task_id': task_id, **whole.summary()},
            default=float)))
        if request.dry_run:
            response.accepted = True
            response.message = f'dry run: {summary}'
            return response
        try:
            first, builder = self.planner.begin(box, start, params, f'{task_id}-grasp')
            answer = self._execute(first, start_time=start_time)
        except (PivotError, SideClientError) as exc:
            answer = None
            response.message = str(exc)
        if answer is not None and not answer.accepted:
            response.message = f'the controller refused the plan: {answer.message}'
        if answer is None or not answer.accepted:
            self.get_logger().warning(f'pivot {task_id} not started: {response.message}')
            return response
        if start_time and answer.start_time > start_time + 1e-6:
            self._not_repeatable(f'pivot {task_id} was planned too late for its start at '
                                 f'{start_time:.3f} s: it starts at {answer.start_time:.3f} s')
        self._task = {'id': task_id, 'plan': first, 'builder': builder,
                      'sequences_left': params.sequences, 'done_s': 0.0,
                      'total_s': whole.plan.duration, 'start_s': answer.start_time}
        self._publish(self.tracker.start(task_id, first.task_id, first.phase[0], summary))
        response.accepted = True
        response.message = f'executing: {summary}'
        if start_time:
            response.message += f'; starts at {answer.start_time:.3f} s' + (
                ' (too late for the inputs or the start asked for: this run will not repeat '
                'bit for bit, see the log)' if self._not_repeating else '')
        self.get_logger().info(response.message)
        return response

    def _checked_start_time(self, start_time: float) -> float:
        """A request's ``start_time`` [s], 0 (at once) or a simulated time still to come.

        Raises:
            PivotError: naming the valid range."""
        now = self.sampled.sim_time()
        valid = (f'valid: 0 (as soon as planned) or a simulated time from now ({now:.2f} s) '
                 f'to {MAX_START_AHEAD_S:.0f} s ahead; {START_LEAD_S:g} s or more ahead '
                 f'repeats bit for bit')
        if start_time == 0.0:
            return 0.0
        if not math.isfinite(start_time) or not now < start_time <= now + MAX_START_AHEAD_S:
            raise PivotError(f'start_time {start_time} s; {valid}')
        return start_time

    def cancel(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Finish the current sequence (box flat), release, balanced stance."""
        response.success = False
        if not self.tracker.running or self._task is None:
            response.message = 'no pivot is running'
            return response
        if self.tracker.canceling:
            response.message = f'{self.tracker.task_id!r} is already being canceled'
            return response
        self.tracker.follow(self.tracker.plan_id, canceling=True)
        response.success = True
        response.message = (f'canceling {self.tracker.task_id!r}: the current segment ends '
                            f'with the box flat, then the hands release it')
        self.get_logger().info(response.message)
        return response

    def _publish_markers(self, whole) -> None:
        markers = MarkerArray()
        for i, box in enumerate(whole.boxes):
            m = Marker(ns='pivot_box_footprints', id=i, type=Marker.LINE_STRIP,
                       action=Marker.ADD)
            m.header.frame_id = 'world'
            m.scale.x = 0.005
            m.color.r, m.color.g, m.color.b, m.color.a = 0.2, 0.6 + 0.4 * (i == 0), 0.2, 1.0
            corners = box.bottom_corners()
            m.points = [Point(x=float(c[0]), y=float(c[1]), z=0.002)
                        for c in list(corners) + [corners[0]]]
            markers.markers.append(m)
        self.pub_markers.publish(markers)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run pivot_manager pivot_manager``."""
    run_node(PivotManagerNode, args)
