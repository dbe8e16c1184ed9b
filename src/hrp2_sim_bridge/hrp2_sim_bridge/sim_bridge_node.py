"""Node ``sim_bridge``: the MuJoCo world as ROS topics, in lockstep with the controller.

Each control tick k (5 ms of simulated time) the bridge publishes the state stamped t_k
(``/sim/robot_state`` first: joints, base pose and the four wrenches in one message, what
the controller reads; then ``/joint_states``, ``/odom``, ``/ft/*``, ``/clock``, ``/imu``,
``/scene/object``, ``/sim/contacts`` — every contact point, the soles on the floor
(``sole_floor``) included), then, with ``lockstep`` on, waits up to ``lockstep_timeout_s``
of wall time for a ``/joint_commands`` message stamped t_k; on time-out it holds the last
command and counts a miss (``/sim/status``). Until the first command arrives it does not
step at all (the world waits for its controller); with ``recorder_node`` set, not until that
node has subscribed to every per-tick state topic either, so that its bag holds the run from
t = 0 (a recorder that matched ``/joint_states`` 2.8 s late lost the first 569 states of a
run once). With ``lockstep`` off it steps at ``real_time_factor`` (0 = as fast as possible)
whatever the commands.

Commands with NaN/inf, mismatched lengths or unknown joint names are rejected (logged,
counted, the last valid command is held); out-of-limit targets are clamped and counted.
A diverged simulation stops stepping and says so on ``/sim/status`` until ``/sim/reset``.
Latched: ``/robot_description``, ``/scene/obstacle`` and ``/sim/scene`` (the whole scene as
JSON, what a re-simulation of a recorded bag rebuilds).

The bridge is the clock: it stamps everything with the simulated time and publishes
``/clock``, and never follows a ``/clock`` itself (``use_sim_time`` is ignored).
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time

import mujoco
import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Vector3, Wrench, \
    WrenchStamped
from hrp2_interfaces.msg import ContactArray, Obstacle, RobotState, SimStatus
from hrp2_interfaces.srv import ResetSim
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from hrp2_description.joint_names import JOINT_NAMES, WORLD_FRAME
from hrp2_description.mujoco_scene import (
    CLEAR_OF_TOES_X, OBJECT_RANGES, OBSTACLE_RANGES, SCENARIOS, ObjectSpec, ObstacleSpec,
    SceneError, SceneSpec, default_scene, validate_scene)
from hrp2_description.direct_subscription import DirectSubscription
from hrp2_description.node_main import NO_SIM_TIME, run_node, service_guard
from hrp2_description.parameters import Param, ParameterError, declare
from hrp2_description.quaternion import (
    level_yaw, quat_xyzw_to_matrix, wxyz_to_xyzw, yaw_quat_xyzw)
from hrp2_description.robot_model import urdf_text
from hrp2_description.wire import (
    FixedLayout, contact_array_bytes, read_joint_command, set_array, set_point, set_pose,
    set_quaternion)
from hrp2_description.world_constants import STATE_HISTORY_DEPTH
from hrp2_tasks.stamps import seconds_to_sec_nanosec, seconds_to_stamp
from hrp2_sim_bridge.simulation import FT_SITES, CommandError, Simulation, SimulationDiverged

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
STATE_QOS = QoSProfile(depth=STATE_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


PARAMETERS = (
    Param('scenario', 'stand', 'world to build', choices=SCENARIOS),
    Param('lockstep', True, 'wait for the command of each tick before stepping'),
    Param('lockstep_timeout_s', 0.5, 'wall time to wait for a command before holding the '
          'last one and counting a miss', 's', 0.01, 60.0),
    Param('real_time_factor', 1.0, 'without lockstep: simulated over wall time '
          '(0 = as fast as possible)', '', 0.0, 100.0),
    Param('recorder_node', '', 'with lockstep: the first step waits until the node of this '
          'name subscribes to every per-tick state topic ("" = no wait)'),
    Param('marker_period_ticks', 20, '/visualization/scene every N ticks', 'ticks', 1, 100000),
    Param('status_period_ticks', 20, '/sim/status every N ticks', 'ticks', 1, 100000),
    Param('obstacle_depth', ObstacleSpec.depth, 'step-over box: size along x', 'm',
          *OBSTACLE_RANGES['depth']),
    Param('obstacle_height', ObstacleSpec.height, 'step-over box: height', 'm',
          *OBSTACLE_RANGES['height']),
    Param('obstacle_width', ObstacleSpec.width, 'step-over box: size along y', 'm',
          *OBSTACLE_RANGES['width']),
    Param('obstacle_x', ObstacleSpec.x, 'step-over box: x of its centre (the near face is at '
          f'obstacle_x - obstacle_depth / 2, at least {CLEAR_OF_TOES_X} m)', 'm',
          *OBSTACLE_RANGES['x']),
    Param('object_width', ObjectSpec.width, 'pivot box: size along y (between the hands)', 'm',
          *OBJECT_RANGES['width']),
    Param('object_depth', ObjectSpec.depth, 'pivot box: size along x', 'm',
          *OBJECT_RANGES['depth']),
    Param('object_height', ObjectSpec.height, 'pivot box: height', 'm',
          *OBJECT_RANGES['height']),
    Param('object_mass', ObjectSpec.mass, 'pivot box: mass', 'kg', *OBJECT_RANGES['mass']),
    Param('object_x', ObjectSpec.x, 'pivot box: x of its centre (its near face at least '
          f'{CLEAR_OF_TOES_X} m)', 'm', *OBJECT_RANGES['x']),
    Param('object_fixed', False, 'pivot box welded to the world (controller tests only)'),
)


@dataclasses.dataclass(frozen=True)
class BridgeConfig:
    """Parameters of the bridge."""

    scenario: str                # stand | stepover | pivot
    lockstep: bool               # wait for the command of each tick
    lockstep_timeout_s: float    # wall time to wait for a command [s]
    real_time_factor: float      # without lockstep; 0 = as fast as possible
    recorder_node: str           # the first step waits for its subscriptions ('' = none)
    marker_period_ticks: int     # /visualization/scene every N ticks
    status_period_ticks: int     # /sim/status every N ticks
    obstacle: ObstacleSpec
    object: ObjectSpec


def _xyzw(q) -> tuple[float, float, float, float]:
    return (q.x, q.y, q.z, q.w)


def _pose(position, quat_xyzw) -> Pose:
    return Pose(position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                orientation=Quaternion(x=float(quat_xyzw[0]), y=float(quat_xyzw[1]),
                                       z=float(quat_xyzw[2]), w=float(quat_xyzw[3])))


def _vec(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def scene_from_request(request: ResetSim.Request) -> SceneSpec:
    """The scene a /sim/reset request asks for; zeros mean the defaults.

    Raises:
        SceneError: unknown scenario, a value outside its range (``validate_scene``), an
            orientation that is not a level unit quaternion.
    """
    spec = default_scene(request.scenario)
    o = request.obstacle
    if spec.obstacle is not None and (o.depth or o.height or o.width):
        spec = dataclasses.replace(spec, obstacle=ObstacleSpec(
            depth=o.depth, height=o.height, width=o.width or ObstacleSpec.width,
            x=o.pose.position.x if o.pose.position.x else ObstacleSpec.x,
            y=o.pose.position.y, yaw=_level_yaw('obstacle', o.pose.orientation)))
    if spec.object is not None:
        size, pose, base = request.object_size, request.object_pose, spec.object
        spec = dataclasses.replace(spec, object=ObjectSpec(
            width=size.y or base.width, depth=size.x or base.depth, height=size.z or base.height,
            mass=request.object_mass or base.mass, x=pose.position.x or base.x,
            y=pose.position.y, yaw=_level_yaw('object', pose.orientation)))
    validate_scene(spec)
    return spec


def _set_wrenches(msg: RobotState, v) -> None:
    for i, wrench in enumerate(msg.wrenches):
        set_point('force')(wrench, v[6 * i:6 * i + 3])
        set_point('torque')(wrench, v[6 * i + 3:6 * i + 6])


def _set_clock(msg: Clock, sec: int, nanosec: int) -> None:
    msg.clock.sec, msg.clock.nanosec = sec, nanosec


def _marker_layout(boxes) -> FixedLayout:
    """The MarkerArray of the scene's boxes (one CUBE each; slot ``pose<i>`` its pose)."""
    markers = MarkerArray()
    slots = {}
    for i, (name, _, _, size) in enumerate(boxes):
        m = Marker(ns=name, id=i, type=Marker.CUBE, action=Marker.ADD)
        m.header.frame_id = WORLD_FRAME
        m.scale = _vec(size)
        if name == 'obstacle':
            m.color.r, m.color.g, m.color.b = 0.8, 0.2, 0.2
        elif name == 'object':
            m.color.r, m.color.g, m.color.b = 0.6, 0.5, 0.3
        else:
            m.color.r, m.color.g, m.color.b = 0.7, 0.7, 0.75
        m.color.a = 1.0
        markers.markers.append(m)
        slots[f'pose{i}'] = (7, set_pose(f'markers.{i}.pose'))
    return FixedLayout(markers, slots, stamp_setter=_set_marker_stamps)


def _set_marker_stamps(msg: MarkerArray, sec: int, nanosec: int) -> None:
    for m in msg.markers:
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec


def _level_yaw(label: str, q) -> float:
    try:
        return level_yaw(_xyzw(q))
    except ValueError as exc:
        raise SceneError(f'{label} pose: {exc}') from None


class SimBridge(Node):
    """MuJoCo simulation node (see module docstring)."""

    def __init__(self, start_loop: bool = True) -> None:
        """Declare parameters, build the world, start the simulation thread.

        Args:
            start_loop: start the stepping thread (benchmarks call :meth:`tick` themselves).
        """
        super().__init__('sim_bridge', parameter_overrides=NO_SIM_TIME)
        v = declare(self, PARAMETERS)
        self.config = BridgeConfig(
            scenario=v['scenario'], lockstep=v['lockstep'],
            lockstep_timeout_s=v['lockstep_timeout_s'],
            real_time_factor=v['real_time_factor'],
            recorder_node=v['recorder_node'],
            marker_period_ticks=v['marker_period_ticks'],
            status_period_ticks=v['status_period_ticks'],
            obstacle=ObstacleSpec(depth=v['obstacle_depth'], height=v['obstacle_height'],
                                  width=v['obstacle_width'], x=v['obstacle_x']),
            object=ObjectSpec(width=v['object_width'], depth=v['object_depth'],
                              height=v['object_height'], mass=v['object_mass'],
                              x=v['object_x'], fixed=v['object_fixed']),
        )
        scene = default_scene(self.config.scenario)
        scene = dataclasses.replace(
            scene, obstacle=self.config.obstacle if scene.obstacle else None,
            object=self.config.object if scene.object else None)
        try:
            validate_scene(scene)
        except SceneError as exc:
            raise ParameterError(f'scene parameters: {exc}') from None
        self.sim = Simulation(scene)
        self._lock = threading.Lock()
        self._command_event = threading.Event()
        self._awaited_stamp = -1.0
        self._got_first_command = False
        self.lockstep_misses = 0
        self.rejected_commands = 0
        self.clamped_commands = 0
        self.ticks = 0
        self._last_reject_log = 0.0
        self._status_message = 'running'
        self._recorder_subscribed = not self.config.recorder_node
        self._recorder_wait_logged = 0.0

        self.pub_clock = self.create_publisher(Clock, '/clock', STATE_QOS)
        self.pub_robot_state = self.create_publisher(RobotState, '/sim/robot_state', STATE_QOS)
        self.pub_joints = self.create_publisher(JointState, '/joint_states', STATE_QOS)
        self.pub_odom = self.create_publisher(Odometry, '/odom', STATE_QOS)
        self.pub_ft = {name: self.create_publisher(WrenchStamped, f'/ft/{name}', STATE_QOS)
                       for name in ('l_ankle', 'r_ankle', 'l_wrist', 'r_wrist')}
        self.pub_imu = self.create_publisher(Imu, '/imu', STATE_QOS)
        self.pub_obstacle = self.create_publisher(Obstacle, '/scene/obstacle', LATCHED)
        self.pub_object = self.create_publisher(PoseStamped, '/scene/object', STATE_QOS)
        self.pub_contacts = self.create_publisher(ContactArray, '/sim/contacts', STATE_QOS)
        self.pub_status = self.create_publisher(SimStatus, '/sim/status', STATE_QOS)
        self.pub_description = self.create_publisher(String, '/robot_description', LATCHED)
        self.pub_scene = self.create_publisher(String, '/sim/scene', LATCHED)
        self.pub_markers = self.create_publisher(MarkerArray, '/visualization/scene', STATE_QOS)
        self._tick_publishers = (self.pub_clock, self.pub_robot_state, self.pub_joints,
                                 self.pub_odom, *self.pub_ft.values(), self.pub_imu,
                                 self.pub_object, self.pub_contacts, self.pub_status)
        # the commands are taken on the sim thread itself, from a node no executor spins:
        # handing each one over from this node's executor cost 0.65 ms per tick (median,
        # measured), and an executor of its own a quarter of the sim's CPU
        self._command_node = Node('sim_bridge_commands', context=self.context,
                                  start_parameter_services=False,
                                  parameter_overrides=NO_SIM_TIME)
        # raw: read by hrp2_description.wire without a message object (20 µs per command)
        self._commands = DirectSubscription(self._command_node, JointState, '/joint_commands',
                                            STATE_QOS, raw=True)
        self.create_service(ResetSim, '/sim/reset', service_guard(
                                self.get_logger(), '/sim/reset', self._on_reset),
                            callback_group=MutuallyExclusiveCallbackGroup())
        self._prepare_messages()
        self.pub_description.publish(String(data=urdf_text()))
        self._publish_scene_obstacle()
        self._publish_scene()
        self._running = start_loop
        self._thread = threading.Thread(target=self._loop, name='sim_loop', daemon=True)
        if start_loop:
            self._thread.start()
        self.get_logger().info(
            f'scenario {self.config.scenario}, lockstep {self.config.lockstep}, '
            f'robot mass {self.sim.robot_mass():.2f} kg')

    # -- commands and reset ---------------------------------------------------------------
    def _on_command(self, blob: bytes) -> None:
        with self._lock:
            try:
                sec, nanosec, names, positions = read_joint_command(blob)
                result = self.sim.set_command(names, positions)
            except (CommandError, ValueError) as exc:
                self.rejected_commands += 1
                now = time.monotonic()
                if now - self._last_reject_log > 1.0:
                    self._last_reject_log = now
                    self.get_logger().warning(
                        f'rejected command ({self.rejected_commands} so far): {exc}')
                return
            self.clamped_commands += result.clamped
            self._got_first_command = True
            if sec + 1e-9 * nanosec + 1e-6 >= self._awaited_stamp:
                self._command_event.set()

    def _on_reset(self, request: ResetSim.Request, response: ResetSim.Response):
        try:
            scene = scene_from_request(request)
        except SceneError as exc:
            response.success = False
            response.message = str(exc)
            return response
        with self._lock:
            self.sim.reset(scene)
            self._markers = None        # the boxes may have other sizes now
            self.lockstep_misses = self.rejected_commands = self.clamped_commands = 0
            self.ticks = 0
            self._got_first_command = False
            self._status_message = 'running'
        self._publish_scene_obstacle()
        self._publish_scene()
        response.success = True
        response.message = f'reset to scenario {scene.scenario}'
        self.get_logger().info(response.message)
        return response

    # -- loop -------------------------------------------------------------------------------
    def _loop(self) -> None:
        period = self.sim.steps_per_control * self.sim.model.opt.timestep
        next_wall = time.monotonic()
        while self._running:
            try:
                self.tick()
            except ExternalShutdownException:
                return          # SIGINT/SIGTERM shut the context down: the node is closing
            except Exception as exc:  # noqa: BLE001 - the loop must survive and report
                if not self._running or not self.context.ok():
                    return
                self.get_logger().error(f'sim loop error: {exc!r}')
                time.sleep(0.1)
            if not self.config.lockstep and self.config.real_time_factor > 0.0:
                next_wall += period / self.config.real_time_factor
                delay = next_wall - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_wall = time.monotonic()

    def tick(self) -> None:
        """Publish the state of t_k, wait for its command (lockstep), step 5 ms."""
        with self._lock:
            state = self.sim.state(with_contacts=False)   # read after /sim/robot_state is out
            diverged = self.sim.diverged
            self._awaited_stamp = state.time
            self._command_event.clear()
        self.publish_state(state)
        if self.ticks % self.config.status_period_ticks == 0:
            self.publish_status()
        if self.ticks % self.config.marker_period_ticks == 0:
            self.publish_markers()
        if diverged:
            time.sleep(0.05)
            return
        if self.config.lockstep:
            if not self._got_first_command:
                self._wait_for_command(0.1)  # the world waits for its controller
                return
            if not self._recorder_subscribed:   # ... and for its recorder; once it is
                # there, t = 0 goes out once more before the first step: the state just
                # published may have gone out before its subscription matched (one clean
                # clone's bag then began at 5 ms on /sim/robot_state)
                self._recorder_subscribed = self._recorder_ready()
                if not self._recorder_subscribed:
                    time.sleep(0.1)
                return
            if not self._wait_for_command(self.config.lockstep_timeout_s):
                with self._lock:
                    self.lockstep_misses += 1
        elif self._running:
            self._take_commands()   # whatever came meanwhile (one per tick, normally)
        with self._lock:
            try:
                self.sim.step()
            except SimulationDiverged as exc:
                self._status_message = str(exc)
                self.get_logger().error(str(exc))
            self.ticks += 1

    def _recorder_ready(self) -> bool:
        """Whether ``recorder_node`` subscribes to every per-tick state topic and each of
        those publishers has matched every subscription the graph shows."""
        name = self.config.recorder_node
        for publisher in self._tick_publishers:
            subscriptions = self.get_subscriptions_info_by_topic(publisher.topic_name)
            if (not any(i.node_name == name for i in subscriptions)
                    or publisher.get_subscription_count() < len(subscriptions)):
                now = time.monotonic()
                if now - self._recorder_wait_logged > 5.0:
                    self._recorder_wait_logged = now
                    self.get_logger().info(f'waiting for {name!r} to subscribe to '
                                           f'{publisher.topic_name} before the first step')
                return False
        return True

    def _wait_for_command(self, timeout_s: float) -> bool:
        """Take commands on this thread until the awaited one came (True) or time ran out."""
        deadline = time.monotonic() + timeout_s
        while not self._command_event.is_set() and self._running:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                break
            if self._commands.wait(remaining):
                self._take_commands()
        return self._command_event.is_set()

    def _take_commands(self) -> None:
        for msg in self._commands.take_all():
            self._on_command(msg)

    # -- publishing ---------------------------------------------------------------------
    def _prepare_messages(self) -> None:
        """The per-tick messages as serialized templates (:mod:`hrp2_description.wire`):
        each tick only writes their numbers and stamps."""
        n = len(JOINT_NAMES)
        robot_state = RobotState(joint_names=list(JOINT_NAMES), wrench_frames=list(FT_SITES),
                                 wrenches=[Wrench() for _ in FT_SITES])
        robot_state.header.frame_id = WORLD_FRAME
        self._wire_robot_state = FixedLayout(robot_state, {
            'positions': (n, set_array('joint_positions')),
            'velocities': (n, set_array('joint_velocities')),
            'base': (7, set_pose('base_pose')),
            'wrenches': (6 * len(FT_SITES), _set_wrenches)})
        self._wire_joints = FixedLayout(JointState(name=list(JOINT_NAMES)), {
            'position': (n, set_array('position')), 'velocity': (n, set_array('velocity')),
            'effort': (n, set_array('effort'))})
        odom = Odometry(child_frame_id='base_link')
        odom.header.frame_id = WORLD_FRAME
        self._wire_odom = FixedLayout(odom, {
            'pose': (7, set_pose('pose.pose')), 'linear': (3, set_point('twist.twist.linear')),
            'angular': (3, set_point('twist.twist.angular'))})
        self._wire_ft = {}
        for name in self.pub_ft:
            msg = WrenchStamped()
            msg.header.frame_id = name
            self._wire_ft[name] = FixedLayout(msg, {'force': (3, set_point('wrench.force')),
                                                    'torque': (3, set_point('wrench.torque'))})
        self._wire_clock = FixedLayout(Clock(), {}, stamp_setter=_set_clock)
        imu = Imu()
        imu.header.frame_id = 'base_link'
        self._wire_imu = FixedLayout(imu, {
            'orientation': (4, set_quaternion('orientation')),
            'gyro': (3, set_point('angular_velocity')),
            'accel': (3, set_point('linear_acceleration'))})
        obj = PoseStamped()
        obj.header.frame_id = WORLD_FRAME
        self._wire_object = FixedLayout(obj, {'pose': (7, set_pose('pose'))})
        self._contacts_were_empty = False
        self._markers: FixedLayout | None = None   # rebuilt when the boxes change (a reset)
        self._marker_shapes: list = []

    def publish_state(self, s) -> None:
        """Publish one state snapshot on every state topic.

        ``/sim/contacts`` is published every tick while there are contacts to report (the
        soles on the floor count) and once when they end (an empty array), not on every
        contact-free tick. A state without its contacts (None) has them read after
        ``/sim/robot_state`` went out: the controller starts 20–35 µs sooner.
        """
        sec, nanosec = seconds_to_sec_nanosec(s.time)
        wrenches = s.wrench_array.reshape(-1)
        base = np.concatenate((s.base_position, s.base_quat_xyzw))
        # the controller's one message first: it starts while the standard topics go out
        self.pub_robot_state.publish(self._wire_robot_state.filled(
            sec, nanosec, positions=s.joint_positions, velocities=s.joint_velocities,
            base=base, wrenches=wrenches))
        self.pub_joints.publish(self._wire_joints.filled(
            sec, nanosec, position=s.joint_positions, velocity=s.joint_velocities,
            effort=s.joint_efforts))
        rotation = quat_xyzw_to_matrix(s.base_quat_xyzw)
        self.pub_odom.publish(self._wire_odom.filled(
            sec, nanosec, pose=base,
            linear=rotation.T @ s.base_linear_velocity,   # REP 105: in the child frame
            angular=s.base_angular_velocity))
        for i, name in enumerate(s.wrenches):
            self.pub_ft[name].publish(self._wire_ft[name].filled(
                sec, nanosec, force=wrenches[6 * i:6 * i + 3],
                torque=wrenches[6 * i + 3:6 * i + 6]))
        # /clock after the state topics: nothing in the lockstep waits for it
        self.pub_clock.publish(self._wire_clock.filled(sec, nanosec))
        self.pub_imu.publish(self._wire_imu.filled(
            sec, nanosec, orientation=s.base_quat_xyzw, gyro=s.imu_gyro, accel=s.imu_accel))
        if s.object_pose is not None:
            self.pub_object.publish(self._wire_object.filled(
                sec, nanosec, pose=np.concatenate(s.object_pose)))
        contacts = s.contacts
        if contacts is None:
            with self._lock:
                if self.sim.time != s.time:
                    return          # a reset came in between: that world has gone
                contacts = self.sim.contacts()
        if contacts or not self._contacts_were_empty:
            self.pub_contacts.publish(contact_array_bytes(sec, nanosec, WORLD_FRAME, [
                ((c.geom1, c.geom2, c.body1, c.body2, c.kind),
                 (*c.position.tolist(), c.distance, c.normal_force)) for c in contacts]))
            self._contacts_were_empty = not contacts

    def publish_status(self) -> None:
        """Publish /sim/status."""
        with self._lock:
            msg = SimStatus(scenario=self.sim.scene.scenario, running=not self.sim.diverged,
                            steps=self.ticks * self.sim.steps_per_control,
                            lockstep_misses=self.lockstep_misses,
                            rejected_commands=self.rejected_commands,
                            clamped_commands=self.clamped_commands,
                            message=self._status_message)
            msg.header.stamp = seconds_to_stamp(self.sim.time)
        self.pub_status.publish(msg)

    def _publish_scene(self) -> None:
        """The whole scene as JSON (latched): what a re-simulation of a bag rebuilds."""
        self.pub_scene.publish(String(data=json.dumps(dataclasses.asdict(self.sim.scene))))

    def _publish_scene_obstacle(self) -> None:
        o = self.sim.scene.obstacle
        msg = Obstacle()
        msg.header.frame_id = WORLD_FRAME
        msg.header.stamp = seconds_to_stamp(self.sim.time)
        if o is not None:
            msg.depth, msg.height, msg.width = o.depth, o.height, o.width
            msg.pose = _pose((o.x, o.y, 0.0), yaw_quat_xyzw(o.yaw))
        self.pub_obstacle.publish(msg)

    def publish_markers(self) -> None:
        """Boxes of every geom (robot links, obstacle, object) in frame world."""
        with self._lock:
            boxes = self.sim.geom_boxes()
            stamp = seconds_to_stamp(self.sim.time)
        shapes = [(name, size.tolist()) for name, _, _, size in boxes]
        if self._markers is None or self._marker_shapes != shapes:   # once per scene
            self._markers = _marker_layout(boxes)
            self._marker_shapes = shapes
        poses = {}
        for i, (_, pos, rot, _) in enumerate(boxes):
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, rot.reshape(9))
            poses[f'pose{i}'] = (*pos, *wxyz_to_xyzw(quat))
        self.pub_markers.publish(self._markers.filled(stamp.sec, stamp.nanosec, **poses))

    def close(self) -> None:
        """Stop the simulation thread."""
        self._running = False
        self._command_event.set()
        self._commands.wake()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._command_node.destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run hrp2_sim_bridge sim_bridge``."""
    run_node(SimBridge, args)
