"""Node ``rmc_controller``: the whole-body controller in lockstep with ``sim_bridge``.

For every ``/sim/robot_state`` stamped t_k (joints, base pose and the four F/T wrenches in
one message, which sim_bridge publishes first each tick) it runs one tick of
:class:`ControllerCore` and publishes ``/joint_commands`` stamped t_k and ``/wbc/state``.
The node waits on that subscription itself and gives its executor (services, watchdog,
parameter services) a pass every 10 ms of wall time; with no state for 0.5 s the executor
alone waits (:meth:`RmcControllerNode.serve`).
Idle, it holds a balanced half-sitting stance. ``/wbc/execute`` validates a WholeBodyPlan
(lengths, NaN, jumps, start close to the current state, feet and hands within reach; on a
thread of its own, the ticks go on meanwhile) and executes it, or refuses it with a message
and keeps standing. A plan is aborted, holding the posture, when
the CoM leaves the support polygon beyond a margin, the QP fails, or the state messages stop
for ``state_timeout_s`` of wall time. With ``command_subscribers`` N > 0 the first command
waits until N subscribers of ``/joint_commands`` are matched (the task scripts pass 2: the sim
and the recorder, so that the bag holds every command from t = 0).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
import time

import numpy as np
from hrp2_interfaces.msg import RobotState, WbcState
from hrp2_interfaces.srv import ExecutePlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, TimeoutException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState

from hrp2_description.direct_subscription import DirectSubscription
from hrp2_description.joint_names import JOINT_NAMES, WORLD_FRAME
from hrp2_description.node_main import NO_SIM_TIME, run_node, service_guard
from hrp2_description.parameters import Param, declare
from hrp2_description.wire import (
    FixedLayout, RobotStateView, read_robot_state, set_array, wbc_state_bytes)
from hrp2_description.world_constants import CONTROL_PERIOD_S, STATE_HISTORY_DEPTH
from rmc_controller.controller import ControllerConfig, ControllerCore
from hrp2_tasks.plan import PROBE_TASK_ID, PlanError, plan_from_msg

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
PUBLISHER_QOS = QoSProfile(depth=STATE_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
FT_FRAMES = ('l_ankle', 'r_ankle', 'l_wrist', 'r_wrist')
SERVICE_PERIOD_S = 0.01   # wall time between executor passes while the ticks run: the
                          # longest a service request or the watchdog waits for its turn
IDLE_AFTER_S = 0.5        # wall time without a state after which serve() leaves the waiting
                          # to the executor


PARAMETERS = (
    # 5 s: in lockstep a stalled sim freezes the physics too, so waiting costs the robot
    # nothing; at 1 s a 1.4 s stall of this machine aborted a step-over
    Param('state_timeout_s', 5.0, 'wall time without /sim/robot_state before an executing plan '
          'aborts', 's', 0.05, 600.0),
    Param('com_abort_margin_m', 0.02, 'a plan aborts when the CoM is this far outside the '
          'support polygon', 'm', 0.0, 0.5),
    Param('gravity_feedforward', True, 'add the static joint torques / kp to the commands'),
    Param('static_balancing', True, "shift the CoM for the hand forces (static balancing "
          "point at the plan's CoM reference); off only for comparisons"),
    Param('sideways_compliance', True, 'both palms yield together to an unequal squeeze of '
          'the box; off only for comparisons'),
    Param('command_subscribers', 0, 'matched /joint_commands subscribers before the first '
          'command (the task scripts pass 2: the sim and the recorder)', '', 0, 100),
)


@dataclasses.dataclass(frozen=True)
class NodeConfig:
    """Node parameters."""

    state_timeout_s: float    # wall time without state before an executing plan aborts [s]
    com_abort_margin_m: float  # CoM outside the support polygon by more than this aborts [m]
    gravity_feedforward: bool
    static_balancing: bool     # keep the static balancing point at the plan's CoM reference
    sideways_compliance: bool  # both palms yield together to an unequal squeeze
    command_subscribers: int   # matched /joint_commands subscribers before the first command


@functools.lru_cache(maxsize=8)
def _input_order(joint_names: tuple[str, ...], wrench_frames: tuple[str, ...]
             ) -> tuple[np.ndarray, dict[str, int]]:
    """Where each of JOINT_NAMES and FT_FRAMES is in a state's arrays (cached: the sim
    sends the same names every tick)."""
    index = {n: i for i, n in enumerate(joint_names)}
    frames = {n: i for i, n in enumerate(wrench_frames)}
    missing = [n for n in JOINT_NAMES if n not in index] + \
        [n for n in FT_FRAMES if n not in frames]
    if missing:
        raise ValueError(f'missing {missing}')
    return np.array([index[n] for n in JOINT_NAMES]), {n: frames[n] for n in FT_FRAMES}


class RmcControllerNode(Node):
    """Thin ROS shell around :class:`ControllerCore`."""

    def __init__(self) -> None:
        super().__init__('rmc_controller', parameter_overrides=NO_SIM_TIME)
        self.config = NodeConfig(**declare(self, PARAMETERS))
        self._restart()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_state_wall = self._wall.now()
        self._state_came_at = -math.inf     # time.monotonic() of the last state (serve)
        self.pub_command = self.create_publisher(JointState, '/joint_commands', PUBLISHER_QOS)
        self.pub_state = self.create_publisher(WbcState, '/wbc/state', PUBLISHER_QOS)
        # raw: read by hrp2_description.wire without message objects (45 µs per message);
        # waited on and taken by serve() itself, the executor takes one now and then
        self._states = DirectSubscription(self, RobotState, '/sim/robot_state', QOS, raw=True,
                                          callback=self._on_state)
        # the command goes out as serialized bytes too: names fixed, the numbers written in
        self._command = FixedLayout(JointState(name=list(JOINT_NAMES)), {
            'position': (len(JOINT_NAMES), set_array('position'))})
        # a callback group of its own: while a request awaits its plan check, the state
        # subscription (default group) goes on ticking
        self.create_service(ExecutePlan, '/wbc/execute', service_guard(
            self.get_logger(), '/wbc/execute', self._on_execute),
            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_timer(0.1, self._watchdog, clock=self._wall)
        self.get_logger().info('rmc_controller ready: holding half-sitting')

    def _restart(self) -> None:
        """A fresh controller core holding half-sitting, no state kept (start, /sim/reset)."""
        self.core = ControllerCore(ControllerConfig(
            com_abort_margin_m=self.config.com_abort_margin_m,
            gravity_feedforward=self.config.gravity_feedforward,
            static_balancing=self.config.static_balancing,
            sideways_compliance=self.config.sideways_compliance))
        self._last_tick = -1.0
        self._commanded = False      # a command went out since the (re)start
        self._waiting_logged = False

    # -- input ----------------------------------------------------------------------------
    def _on_state(self, blob: bytes) -> None:
        try:
            msg = read_robot_state(blob)
        except ValueError as exc:
            self.get_logger().error(f'/sim/robot_state ignored: {exc}', throttle_duration_sec=1.0)
            return
        stamp = msg.sec + 1e-9 * msg.nanosec
        if stamp < self._last_tick - 0.5 * CONTROL_PERIOD_S:
            # the sim's clock went back: it was reset (/sim/reset) and stands in half-sitting
            # again; what the controller held (plan, stamps, last command) belongs to before
            running = self.core.plan.task_id if self.core.plan is not None else ''
            self.get_logger().warning(
                f'sim time went back from {self._last_tick:.3f} s to {stamp:.3f} s (a sim '
                f'reset): controller restarted, holding half-sitting'
                + (f'; plan {running!r} dropped' if running else ''))
            self._restart()
        self._last_state_wall = self._wall.now()
        self._state_came_at = time.monotonic()
        if not self._commanded and not self._command_subscribers_matched():
            return      # the sim repeats t = 0 until it has a command: nothing is lost
        if stamp <= self._last_tick and self._commanded:
            # the sim repeats t = 0: the same command again
            self.pub_command.publish(self._command.filled(msg.sec, msg.nanosec))
            return
        self._last_tick = stamp
        self.tick(stamp, msg)

    def _command_subscribers_matched(self) -> bool:
        """Whether ``/joint_commands`` reaches everyone it must before the first command.

        A volatile subscriber matched after a message was published never gets it: a recorder
        that matched late lost the first commands (CI, under load) and the bag could not be
        re-simulated. So the first command waits until ``command_subscribers`` subscriptions
        (the sim, and the recorder when one runs) are matched; later commands never wait.
        """
        matched = self.pub_command.get_subscription_count()
        if matched >= self.config.command_subscribers:
            return True
        if not self._waiting_logged:
            self._waiting_logged = True
            self.get_logger().info(
                f'waiting for {self.config.command_subscribers} subscribers of '
                f'/joint_commands before the first command ({matched} matched so far)')
        return False

    # -- control --------------------------------------------------------------------------
    def _inputs(self, state: RobotStateView) -> tuple[np.ndarray, dict]:
        """Measured configuration and wrist/ankle forces of a robot state.

        Raises:
            ValueError: a joint or F/T frame is missing, or the arrays do not match.
        """
        if len(state.joint_positions) != len(state.joint_names) or \
                len(state.wrenches) != len(state.wrench_frames):
            raise ValueError(f'{len(state.joint_names)} joint names for '
                             f'{len(state.joint_positions)} positions, '
                             f'{len(state.wrench_frames)} wrench frames for '
                             f'{len(state.wrenches)} wrenches')
        joints, wrenches = _input_order(state.joint_names, state.wrench_frames)
        base = state.base_pose
        q = self.core.measured_configuration(state.joint_positions[joints], base[:3], base[3:])
        return q, {name: state.wrenches[i, :3] for name, i in wrenches.items()}

    def tick(self, now: float, state: RobotStateView) -> None:
        """One control period on the robot state stamped ``now``."""
        try:
            q, wrenches = self._inputs(state)
        except ValueError as exc:
            self.get_logger().error(f'/sim/robot_state at t = {now:.3f} s ignored: {exc}',
                                    throttle_duration_sec=1.0)
            return
        try:
            out = self.core.tick(now, q, wrenches)
        except Exception as exc:  # noqa: BLE001 - a bad plan must not end the node
            if self.core.plan is None:
                raise
            self.core.abort(f'plan {self.core.plan.task_id!r} aborted: the controller failed '
                            f'on it ({type(exc).__name__}: {exc})')
            self.get_logger().error(self.core.reason)
            out = self.core.tick(now, q, wrenches)   # holding what the reference has now
        if out.event:
            self.get_logger().info(out.event)
        self.pub_command.publish(self._command.filled(state.sec, state.nanosec,
                                                      position=out.command))
        self._commanded = True
        # serialized here (hrp2_description.wire): building the message and rclpy's
        # conversion of it cost the controller ~30 µs per tick
        self.pub_state.publish(wbc_state_bytes(
            state.sec, state.nanosec, WORLD_FRAME,
            (out.com, out.com_reference, (*out.balancing_point, 0.0),
             (*out.balancing_point_reference, 0.0), (*out.balance_shift, 0.0)),
            out.support_polygon, float(out.com_margin), float(out.qp.solve_time_s),
            int(out.qp.iterations), out.qp.status, list(out.task_errors),
            list(out.task_errors.values()), out.hand_forces, out.phase,
            self.core.plan.task_id if self.core.plan else '', float(out.progress)))
        self.core.prepare_next()    # off the path from the next state to its command

    async def _on_execute(self, request: ExecutePlan.Request,
                          response: ExecutePlan.Response) -> ExecutePlan.Response:
        """Decode and check the plan on a thread of its own (a long plan takes a good part of
        a second), so that the executor goes on ticking meanwhile; then start it here, at
        the tick the check ended (where the robot is then)."""
        if request.plan.task_id == PROBE_TASK_ID:
            response.accepted = False
            response.message = 'plan refused: a connection probe (no plan), answered'
            return response
        if self._last_tick < 0.0:
            response.accepted = False
            response.message = ('plan refused: no robot state received yet (the controller is '
                                'not in the loop with the sim; retry when /wbc/state flows)')
            return response
        executor = self.executor
        checked = Future(executor=executor)

        def check() -> None:
            try:
                plan = plan_from_msg(request.plan)
                self.core.check_plan(plan)
                checked.set_result(plan)
            except Exception as exc:  # noqa: BLE001 - handed back to the service callback
                checked.set_exception(exc)
            executor.wake()       # resume the waiting request now, not at the next
            self._states.wake()   # message or executor pass (serve)
        threading.Thread(target=check, name='plan-check', daemon=True).start()
        try:
            plan = await checked
            response.message = self.core.start_plan(plan, self._last_tick + CONTROL_PERIOD_S,
                                                    replace=request.replace,
                                                    replace_from=request.replace_from,
                                                    checked=True,
                                                    start_time=request.start_time)
            response.accepted = True
            response.start_time = self.core.start_time_of(plan)
        except PlanError as exc:
            response.accepted = False
            response.message = f'plan refused: {exc}'
            self.get_logger().warning(response.message)
        return response

    def serve(self, executor: Executor) -> None:
        """Run the node until its context shuts down: every ``/sim/robot_state`` straight
        from its subscription (:meth:`_on_state`), the executor's other callbacks (services,
        the watchdog, the parameter services) in a pass every ``SERVICE_PERIOD_S`` and
        whenever something wakes the loop (a plan check that ended). With no state for
        ``IDLE_AFTER_S`` the executor alone waits (and ticks on the next state).

        An executor pass per state message (rclpy rebuilds its wait set from every entity
        of the node each pass, in Python) cost ~0.3 ms of CPU a tick, a quarter of the
        controller's, on two cores that the lockstep graph is short of.
        """
        next_pass = 0.0
        while self.context.ok():
            if time.monotonic() - self._state_came_at > IDLE_AFTER_S:
                # no sim ticking: the executor waits on everything, the state subscription
                # too (its callback ticks); a pass every 10 ms took 7 % of a core idle
                executor.spin_once(timeout_sec=0.1)
                continue
            got_state = self._states.wait(SERVICE_PERIOD_S)
            if got_state:
                for blob in self._states.take_all():
                    self._on_state(blob)
            now = time.monotonic()
            if not got_state or now >= next_pass:   # woken, idle, or the period is over
                next_pass = now + SERVICE_PERIOD_S
                _executor_pass(executor)

    def _watchdog(self) -> None:
        silent = (self._wall.now() - self._last_state_wall).nanoseconds * 1e-9
        if self.core.mode == 'executing' and silent > self.config.state_timeout_s:
            self.core.abort(f'state messages stopped for {silent:.1f} s')
            self.get_logger().error(self.core.reason)


def _executor_pass(executor: Executor) -> None:
    """Run every callback ``executor`` has ready now (one wait of zero timeout)."""
    while True:
        try:
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0.0)
        except TimeoutException:
            return
        handler()
        if handler.exception() is not None:
            raise handler.exception()


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rmc_controller rmc_controller``."""
    run_node(RmcControllerNode, args)
