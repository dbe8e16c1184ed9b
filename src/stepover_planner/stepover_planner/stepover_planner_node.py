"""Node ``stepover_planner``: ``/stepover/request`` plans a step-over and hands it to the
controller; ``/task/status`` follows it through its phases.

A request with an all-zero obstacle uses the last ``/scene/obstacle``. The node asks
``/feasibility/check``, plans with :class:`stepover_planner.planner.StepOverPlanner` from the
measured state (``/joint_states`` + ``/odom``), and unless ``dry_run`` sends the plan to
``/wbc/execute``. Infeasible or unsafe obstacles, bad input, requests while a task runs and
(unless a dry run) a requested obstacle that is not the one on ``/scene/obstacle`` (both are
named) get accepted=false with the reason and numbers; nothing moves. The ``/stepover``
action (``hrp2_interfaces/action/StepOver``) runs the same task with feedback and a result
(:mod:`hrp2_tasks.task_action`).

Service calls made from inside a service callback go through a private helper node with its
own executor (the node's single-threaded executor is busy running the callback).

``/stepover/cancel`` replaces the running plan (``/wbc/execute`` with ``replace``) by its
own rest up to the next moment both feet are on the floor, followed by the CoM moving to the
centre of the two soles and a hold: the robot ends balanced on both feet wherever it was (a
foot in the air finishes its swing first). If the feet are not side by side there (the
front foot landed beyond the obstacle), the plan is first played backwards to the last
moment they were: the front foot comes back over the obstacle the way it went, and the next
request can start (it needs the feet side by side). The task then ends CANCELED.

``/stepover/stance`` (``std_srvs/Trigger``) brings the feet side by side from any other
stance with both feet down and no obstacle between them: the front foot steps back beside the
rear one (task id ``stance-N`` on ``/task/status``); refused while a task runs, when the feet
are already side by side, or when the obstacle lies between them (then only ``/sim/reset``).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
from geometry_msgs.msg import Point
from hrp2_interfaces.action import StepOver as StepOverAction
from hrp2_interfaces.msg import Obstacle as ObstacleMsg
from hrp2_interfaces.msg import TaskStatus, WbcState, WholeBodyPlan
from hrp2_interfaces.srv import CheckFeasibility, ExecutePlan, RequestStepOver
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from hrp2_description.joint_names import JOINT_NAMES, WORLD_FRAME
from hrp2_description.node_main import NO_SIM_TIME, run_node, service_guard
from hrp2_description.quaternion import level_yaw
from hrp2_description.robot_model import configuration, load_pinocchio_model
from hrp2_tasks.plan import plan_to_msg
from hrp2_tasks.side_client import SideClient, SideClientError, TaskSamples, execute_probe
from hrp2_tasks.stamps import header_seconds, seconds_to_stamp
from hrp2_tasks.task_action import TaskAction
from hrp2_tasks.task_tracker import RUNNING, Status, TaskTracker
from hrp2_tasks.start_state import start_state_from_configuration
from stepover_planner.planner import Feasibility, Obstacle, PlanningError, StepOverPlanner



STATUS_RATE_HZ = 10.0
SCENE_SIZE_TOLERANCE_M = 0.005      # a requested obstacle within these of the perceived one
SCENE_POSITION_TOLERANCE_M = 0.01   # is that one
SCENE_YAW_TOLERANCE_RAD = math.radians(2.0)
FLOOR_TOLERANCE_M = 0.005           # an obstacle pose this far off the floor is refused


class StepOverPlannerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__('stepover_planner', parameter_overrides=NO_SIM_TIME)
        self.planner = StepOverPlanner()
        self.model = load_pinocchio_model()
        self.obstacle: ObstacleMsg | None = None
        self.joints: JointState | None = None
        self.odom: Odometry | None = None
        self.tracker = TaskTracker('stepover', status_period_s=1.0 / STATUS_RATE_HZ)
        self.plan = None          # the running Plan
        self._canceled_at = None  # task progress when a cancel began (None: not canceled)
        self._ids = itertools.count(1)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(ObstacleMsg, '/scene/obstacle', self._on_obstacle, latched)
        # /joint_states and /odom are read only when a request comes (see _fresh_state), and
        # /wbc/state and /clock (200 Hz) are sampled at 20 Hz, not handled per message:
        # decoding all three at 200 Hz cost this node a third of a core
        self.pub_status = self.create_publisher(TaskStatus, '/task/status', 10)
        self.sampled = TaskSamples(self, 'stepover_planner_sampled', self.tracker, self._on_wbc,
                                   self._publish)
        self.pub_markers = self.create_publisher(MarkerArray, '/visualization/stepover_plan',
                                                 latched)
        # the last plan and its numbers (JSON: control points, phases, clearance) for bags,
        # figures and replay
        self.pub_plan = self.create_publisher(WholeBodyPlan, '/stepover/plan', latched)
        self.pub_summary = self.create_publisher(String, '/stepover/plan_summary', latched)
        self.create_service(RequestStepOver, '/stepover/request', service_guard(
            self.get_logger(), '/stepover/request', self.request))
        self.create_service(Trigger, '/stepover/cancel', service_guard(
            self.get_logger(), '/stepover/cancel', self.cancel))
        self.create_service(Trigger, '/stepover/stance', service_guard(
            self.get_logger(), '/stepover/stance', self.stance))
        # private client node + executor for calls made inside a service callback
        self.side = SideClient('stepover_planner_client')
        self.cli_feasibility = self.side.client(CheckFeasibility, '/feasibility/check',
                                                CheckFeasibility.Request(depth=0.05, height=0.1))
        self.cli_execute = self.side.client(ExecutePlan, '/wbc/execute', execute_probe())
        self.action = TaskAction(self, StepOverAction, '/stepover', self._start_goal,
                                 self._cancel_goal)

    # -- inputs ---------------------------------------------------------------------------
    def _on_obstacle(self, msg: ObstacleMsg) -> None:
        self.obstacle = msg

    def _fresh_state(self) -> None:
        """The latest /joint_states and /odom, read through the side client."""
        got = self.side.latest({'joints': (JointState, '/joint_states'),
                                'odom': (Odometry, '/odom')})
        self.joints, self.odom = got.get('joints'), got.get('odom')

    def _on_wbc(self, msg: WbcState) -> None:
        progress = msg.plan_progress
        if self.tracker.canceling and self._canceled_at is not None:
            # the cancel plan's own progress, carried on from where the task was: the task's
            # progress never goes back (it went from 31 % to 2 % when a cancel began)
            progress = self._canceled_at + (1.0 - self._canceled_at) * progress
        status = self.tracker.observe(msg.task_id, msg.phase, progress, header_seconds(msg))
        if status is not None:
            self._publish(status)

    def _publish(self, status) -> None:
        msg = TaskStatus(task_id=status.task_id, task='stepover', state=status.state,
                         phase=status.phase, progress=float(status.progress),
                         message=status.message)
        msg.header.stamp = seconds_to_stamp(self.sampled.sim_time())
        self.pub_status.publish(msg)
        self.action.update(status)

    # -- the /stepover action (the same task as /stepover/request) ---------------------------
    def _start_goal(self, goal) -> tuple[bool, str, str, dict]:
        r = self.request(RequestStepOver.Request(obstacle=goal.obstacle),
                         RequestStepOver.Response())
        return r.accepted, r.message, r.task_id, {
            'step_length': r.step_length, 'obstacle_distance': r.obstacle_distance,
            'min_clearance': r.min_clearance, 'duration': r.duration}

    def _cancel_goal(self) -> tuple[bool, str]:
        r = self.cancel(Trigger.Request(), Trigger.Response())
        return r.success, r.message

    # -- services -------------------------------------------------------------------------
    def _call(self, client, request, timeout_s: float):
        try:
            return self.side.call(client, request, timeout_s)
        except SideClientError as exc:
            raise PlanningError(str(exc)) from exc

    def _obstacle_from(self, msg: ObstacleMsg) -> Obstacle:
        """The requested box (an all-zero one: the perceived ``/scene/obstacle``).

        Raises:
            PlanningError: another frame than the world, a value that is not finite or not
                positive, a box that does not stand level on the floor.
        """
        if msg.depth == 0.0 and msg.height == 0.0 and msg.width == 0.0:
            if self.obstacle is None:
                raise PlanningError('the request has no obstacle and none is perceived on '
                                    '/scene/obstacle')
            msg = self.obstacle
        if msg.header.frame_id not in ('', WORLD_FRAME):
            raise PlanningError(f'obstacle frame {msg.header.frame_id!r}: give the box in the '
                                f'{WORLD_FRAME!r} frame (or leave frame_id empty)')
        p = msg.pose.position
        sizes = (msg.depth, msg.height, msg.width)
        if not all(math.isfinite(v) and v > 0.0 for v in sizes):
            raise PlanningError('obstacle depth, height and width must be positive numbers, '
                                f'got {msg.depth}, {msg.height} and {msg.width} m')
        if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
            raise PlanningError(f'obstacle position ({p.x}, {p.y}, {p.z}) is not finite')
        if abs(p.z) > FLOOR_TOLERANCE_M:
            raise PlanningError(f'obstacle pose z = {p.z:.3f} m: the pose is the centre of the '
                                'bottom face of a box standing on the floor (z = 0)')
        q = msg.pose.orientation
        try:
            yaw = level_yaw((q.x, q.y, q.z, q.w))
        except ValueError as exc:
            raise PlanningError(f'obstacle pose: {exc}') from None
        return Obstacle(float(msg.depth), float(msg.height), float(msg.width),
                        float(p.x), float(p.y), yaw)

    def request(self, request: RequestStepOver.Request,
                response: RequestStepOver.Response) -> RequestStepOver.Response:
        """Plan (and unless dry_run, start) a step-over; see the module docstring."""
        response.accepted = False
        try:
            if self.tracker.running:
                raise PlanningError(self.tracker.busy_message())
            obstacle = self._obstacle_from(request.obstacle)
            self._fresh_state()
            if self.joints is None or self.odom is None:
                raise PlanningError('no /joint_states or /odom received yet')
            check = self._call(self.cli_feasibility, CheckFeasibility.Request(
                depth=obstacle.depth, height=obstacle.height), 10.0)
            feasibility = Feasibility(
                check.feasible, check.max_height_for_depth, check.max_depth_for_height,
                check.step_length_vo1, check.step_length_vo2, check.waist_x_vo1,
                check.waist_z_vo1, check.waist_x_vo2, check.waist_z_vo2, check.message)
            result = self.planner.plan(obstacle, feasibility, self._start_state(),
                                       task_id=f'stepover-{next(self._ids)}')
        except PlanningError as exc:
            response.message = str(exc)
            self.get_logger().warning(f'step-over refused: {exc}')
            return response
        response.task_id = result.plan.task_id
        response.step_length = result.step_length
        response.obstacle_distance = result.obstacle_distance
        response.min_clearance = result.min_clearance
        response.duration = result.duration
        summary = (f'step {result.step_length * 1000:.0f} mm (database '
                   f'{result.step_length_database * 1000:.0f} mm), x_o '
                   f'{result.obstacle_distance * 1000:.0f} mm, waist '
                   f'{result.waist_height * 1000:.0f}/{result.waist_low * 1000:.0f} mm, min '
                   f'clearance {result.min_clearance * 1000:.1f} mm ({result.min_clearance_at}), '
                   f'{result.duration:.1f} s, planned in {result.planning_time_s:.2f} s')
        self._publish_markers(result)
        self.pub_plan.publish(plan_to_msg(result.plan))
        self.pub_summary.publish(String(data=json.dumps(
            {'dry_run': bool(request.dry_run), 'obstacle': dataclasses.asdict(obstacle),
             **result.summary()}, default=float)))
        mismatch = self._scene_mismatch(request.obstacle, obstacle)
        if request.dry_run:
            response.accepted = True
            response.message = f'dry run: {summary}' + (f' (note: {mismatch})' if mismatch
                                                         else '')
            return response
        if mismatch:
            response.message = (f'{mismatch}: ask for the box in the scene (an all-zero '
                                'obstacle) or reset the sim to yours (/sim/reset)')
            self.get_logger().warning(f'step-over refused: {response.message}')
            return response
        failure = self._run(result.plan, summary, 'plan')
        if failure:
            response.message = failure
            return response
        response.accepted = True
        response.message = f'executing: {summary}'
        self.get_logger().info(response.message)
        return response

    def cancel(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Bring the robot to a balanced stance on both feet (see the module docstring)."""
        response.success = False
        if not self.tracker.running or self.plan is None:
            response.message = 'no step-over is running'
            return response
        if self.tracker.canceling:
            response.message = f'{self.tracker.task_id!r} is already being canceled'
            return response
        plan = self.plan
        k_now = int(round(self.tracker.progress * (plan.n - 1)))
        try:
            recovery = self.planner.cancel_plan(plan, k_now, f'{self.tracker.task_id}-cancel')
            answer = self._call(self.cli_execute, ExecutePlan.Request(
                plan=plan_to_msg(recovery), replace=True, replace_from=k_now * plan.dt), 10.0)
        except PlanningError as exc:
            response.message = f'cancel failed: {exc}'
            return response
        if not answer.accepted:
            response.message = f'the controller refused the cancel plan: {answer.message}'
            return response
        self.tracker.follow(recovery.task_id, canceling=True)
        self._canceled_at = self.tracker.progress
        self._publish(Status(self.tracker.task_id, 'stepover', RUNNING, 'cancel',
                             self.tracker.progress, 'canceling'))
        response.success = True
        response.message = (f'canceling at {k_now * plan.dt:.2f} s ({plan.phase[k_now]}): '
                            f'{recovery.duration:.1f} s to a balanced stance'
                            + (', the plan played back until the feet are side by side'
                               if 'cancel_back' in recovery.phase else ''))
        self.get_logger().info(response.message)
        return response

    def _scene_mismatch(self, asked: ObstacleMsg, obstacle: Obstacle) -> str:
        """'' when the requested obstacle is the perceived one (or none was given), else both
        in words: a plan for another box than the one in the world must not run."""
        if asked.depth == 0.0 and asked.height == 0.0 and asked.width == 0.0:
            return ''

        def box(o: Obstacle) -> str:
            return (f'{o.depth * 1000:.0f} x {o.height * 1000:.0f} x {o.width * 1000:.0f} mm '
                    f'(depth x height x width), near face at x = {o.near_x:.3f} m, yaw '
                    f'{math.degrees(o.yaw):.1f} deg')
        if self.obstacle is None:
            return 'no /scene/obstacle received yet (the box in the world is not known)'
        scene = self._perceived_obstacle()
        if scene is None:
            return f'the requested obstacle, {box(obstacle)}, is not in the scene (it has none)'
        sizes = [(obstacle.depth, scene.depth), (obstacle.height, scene.height),
                 (obstacle.width, scene.width)]
        places = [(obstacle.x, scene.x), (obstacle.y, scene.y)]
        turn = abs(math.remainder(obstacle.yaw - scene.yaw, 2.0 * math.pi))
        if all(abs(a - b) <= SCENE_SIZE_TOLERANCE_M for a, b in sizes) and \
                all(abs(a - b) <= SCENE_POSITION_TOLERANCE_M for a, b in places) and \
                turn <= SCENE_YAW_TOLERANCE_RAD:
            return ''
        return f'the requested obstacle, {box(obstacle)}, is not the one in the scene, {box(scene)}'

    def _perceived_obstacle(self) -> Obstacle | None:
        """The obstacle on /scene/obstacle, None when there is none."""
        if self.obstacle is None or self.obstacle.depth <= 0.0:
            return None
        return self._obstacle_from(self.obstacle)

    def stance(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Step the front foot back beside the rear one (see the module docstring)."""
        response.success = False
        if self.tracker.running:
            response.message = self.tracker.busy_message()
            return response
        self._fresh_state()
        if self.joints is None or self.odom is None:
            response.message = 'no /joint_states or /odom received yet'
            return response
        try:
            plan = self.planner.stance_plan(self._start_state(), self._perceived_obstacle(),
                                            f'stance-{next(self._ids)}')
        except PlanningError as exc:
            response.message = str(exc)
            return response
        summary = f'front foot back beside the rear one, {plan.duration:.1f} s'
        failure = self._run(plan, summary, 'stance plan')
        if failure:
            response.message = failure
            return response
        response.success = True
        response.message = f'{plan.task_id}: {summary}'
        self.get_logger().info(response.message)
        return response

    def _run(self, plan, summary: str, what: str) -> str:
        """Send ``plan`` to the controller and track it as the running task; '' when it
        runs, else why not."""
        try:
            answer = self._call(self.cli_execute, ExecutePlan.Request(plan=plan_to_msg(plan)),
                                10.0)
            failure = '' if answer.accepted else \
                f'the controller refused the {what}: {answer.message}'
        except PlanningError as exc:
            failure = str(exc)
        if failure:
            self.get_logger().warning(f'{plan.task_id} not started: {failure}')
            return failure
        self.plan, self._canceled_at = plan, None
        self._publish(self.tracker.start(plan.task_id, plan.task_id, plan.phase[0], summary))
        return ''

    def _start_state(self):
        index = {n: i for i, n in enumerate(self.joints.name)}
        joints = np.array([self.joints.position[index[n]] for n in JOINT_NAMES])
        p, o = self.odom.pose.pose.position, self.odom.pose.pose.orientation
        q = configuration(self.model, joints, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        return start_state_from_configuration(q)

    def _publish_markers(self, result) -> None:
        markers = MarkerArray()
        plan = result.plan
        for i, (name, arr) in enumerate((('left', plan.left_foot), ('right', plan.right_foot))):
            m = Marker(ns='stepover_foot_paths', id=i, type=Marker.LINE_STRIP,
                       action=Marker.ADD)
            m.header.frame_id = 'world'
            m.scale.x = 0.01
            m.color.r, m.color.g, m.color.b, m.color.a = (0.1, 0.4, 1.0, 1.0) if i == 0 else \
                (1.0, 0.4, 0.1, 1.0)
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in arr[::20]]
            markers.markers.append(m)
        self.pub_markers.publish(markers)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run stepover_planner stepover_planner``."""
    run_node(StepOverPlannerNode, args)
