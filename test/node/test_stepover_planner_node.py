"""stepover_planner with sim_bridge, feasibility_server and rmc_controller as real processes:
dry runs, refusals with numbers, the perceived obstacle, busy refusal, status, fuzzing."""

import math
import os
import time

import pytest
from fuzzing import ANY_FLOAT, EXAMPLES, FRAMES, FUZZ, internal_error, quaternions
from hrp2_bringup.graph import NodeSpec
from hrp2_interfaces.msg import ContactArray, Obstacle, SimStatus, TaskStatus, WbcState
from hrp2_interfaces.srv import RequestStepOver
from hrp2_tasks.stamps import header_seconds
from hypothesis import assume, given, settings
from hypothesis import example as hypothesis_example
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sim_time import spin_sim_seconds
from std_srvs.srv import Trigger

QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
FEEDBACK_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)  # all kept
BUSY_EXAMPLES = 40      # random requests while a step-over runs


def _obstacle(depth, height, x=0.40, width=0.6):
    o = Obstacle(depth=depth, height=height, width=width)
    o.header.frame_id = 'world'
    o.pose.position.x = x
    o.pose.orientation.w = 1.0
    return o


@pytest.fixture
def stack(graph):
    return _start_stack(graph)


@pytest.fixture(scope='module')
def shared_stack(tmp_path_factory):
    """One stack for the tests in which nothing moves (refusals): 6 starts fewer."""
    from hrp2_bringup.graph import Graph
    g = Graph(tmp_path_factory.mktemp('refusals') / 'logs', use_sim_time=False)
    yield _start_stack(g)
    g.stop()


def _start_stack(graph):
    graph.start_all([
        NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': 'stepover'},
                 wait_for_topics=('/joint_states',)),
        NodeSpec('feasibility_service', 'feasibility_server',
                 wait_for_services=('/feasibility/check',)),
        NodeSpec('rmc_controller', 'rmc_controller', wait_for_services=('/wbc/execute',)),
        NodeSpec('stepover_planner', 'stepover_planner',
                 wait_for_services=('/stepover/request',))])
    seen = {'odom': [], 'status': []}
    graph.node.create_subscription(Odometry, '/odom', seen['odom'].append, QOS)
    graph.node.create_subscription(TaskStatus, '/task/status', seen['status'].append, QOS)
    assert graph.spin_until(lambda: len(seen['odom']) > 5, timeout_s=60)
    # the controller in the loop: a plan sent before is refused (no robot state yet)
    assert graph.wait_for_message(WbcState, '/wbc/state', timeout_s=60)

    def request(obstacle, dry_run=False):
        for _ in range(20):
            r = graph.call(RequestStepOver, '/stepover/request',
                           RequestStepOver.Request(obstacle=obstacle, dry_run=dry_run),
                           timeout_s=120)
            # the planner's first /joint_states, /odom and latched /scene/obstacle may still be
            # on their way right after it comes up
            if 'received yet' not in r.message and 'none is perceived' not in r.message:
                return r
            graph.spin_until(lambda: False, timeout_s=0.5)
        return r
    return graph, request, seen


def _base(seen):
    p = seen['odom'][-1].pose.pose.position
    return (p.x, p.y, p.z)


@st.composite
def _stepover_requests(draw):
    """Obstacles of any contents (NaN/inf/negative/huge sizes, other frames, positions off
    the floor, tilted or zero quaternions), dry runs or not. A request that could start
    the robot (an all-zero obstacle, i.e. the box in the scene, without dry_run) is kept
    out: a step-over is not what this test is about."""
    size = st.one_of(ANY_FLOAT, st.floats(0.0, 0.4), st.just(0.0))
    o = Obstacle(depth=draw(size), height=draw(size), width=draw(size))
    o.header.frame_id = draw(FRAMES)
    place = st.one_of(ANY_FLOAT, st.floats(-1.0, 2.0), st.just(0.0))
    o.pose.position.x, o.pose.position.y = draw(place), draw(place)
    o.pose.position.z = draw(st.one_of(st.just(0.0), ANY_FLOAT))
    (o.pose.orientation.x, o.pose.orientation.y, o.pose.orientation.z,
     o.pose.orientation.w) = draw(quaternions())
    dry_run = draw(st.booleans())
    assume(dry_run or o.depth != 0.0 or o.height != 0.0 or o.width != 0.0)
    return RequestStepOver.Request(obstacle=o, dry_run=dry_run), draw(st.booleans())


def test_dry_run_gives_the_numbers_and_nothing_moves(stack):
    graph, request, seen = stack
    before = _base(seen)
    r = request(Obstacle(), dry_run=True)  # all-zero obstacle: the perceived /scene/obstacle
    assert r.accepted, r.message
    assert 'dry run' in r.message
    assert 0.30 < r.step_length < 0.45
    assert r.obstacle_distance > 0.13 and r.min_clearance >= 0.015 and r.duration > 20.0
    assert spin_sim_seconds(graph, seen['odom'], 2.0)
    assert math.dist(before, _base(seen)) < 0.002
    assert not [s for s in seen['status'] if s.state == TaskStatus.RUNNING]


@pytest.mark.wall_clock
def test_busy_refusal_status_and_cancel_mid_swing(stack):
    """Start the paper's step-over; a second request is refused as busy; cancel while the
    front foot is in the air: the swing finishes beyond the obstacle, the plan plays back
    until the feet are side by side again, the robot ends balanced on both feet, the task
    ends CANCELED, and a new request is accepted (it needs the feet side by side)."""
    graph, request, seen = stack
    wbc, touches, stamps = [], [], []
    graph.collect(WbcState, '/wbc/state', wbc)
    # each status's stamp against the simulated time when it arrives (the newest /odom)
    graph.node.create_subscription(TaskStatus, '/task/status', lambda m: stamps.append(
        (header_seconds(m), header_seconds(seen['odom'][-1]))), QOS)
    graph.collect(ContactArray, '/sim/contacts', lambda m: touches.extend(
        c for c in m.contacts if c.kind == 'robot_obstacle'))
    nothing = graph.call(Trigger, '/stepover/cancel', Trigger.Request(), timeout_s=10)
    assert not nothing.success and 'no step-over' in nothing.message
    r = request(_obstacle(0.05, 0.15))
    assert r.accepted, r.message
    second = request(_obstacle(0.05, 0.15), dry_run=True)
    assert not second.accepted and 'busy' in second.message
    busy = []

    @settings(FUZZ, max_examples=BUSY_EXAMPLES)
    @given(example=_stepover_requests())
    def while_busy(example):          # any request at all while a task runs: busy
        answer = graph.call(RequestStepOver, '/stepover/request', example[0], timeout_s=30)
        busy.append(answer)
        assert not answer.accepted and 'busy' in answer.message, answer.message
    while_busy()
    assert len(busy) == BUSY_EXAMPLES
    assert graph.spin_until(lambda: any(s.phase == 'phase1_front_foot' for s in seen['status']),
                            timeout_s=240)
    assert spin_sim_seconds(graph, seen['odom'], 1.0)  # well into the swing
    running = [s for s in seen['status'] if s.state == TaskStatus.RUNNING]
    assert running[-1].task_id == r.task_id and running[-1].task == 'stepover'
    progress = [s.progress for s in running]
    assert progress == sorted(progress) and progress[-1] > 0.3
    cancel = graph.call(Trigger, '/stepover/cancel', Trigger.Request(), timeout_s=10)
    assert cancel.success, cancel.message
    assert 'phase1_front_foot' in cancel.message
    final = (TaskStatus.SUCCEEDED, TaskStatus.FAILED, TaskStatus.CANCELED)
    assert graph.spin_until(lambda: any(s.state in final for s in seen['status']),
                            timeout_s=240)
    end = next(s for s in seen['status'] if s.state in final)
    assert end.state == TaskStatus.CANCELED, end.message
    assert spin_sim_seconds(graph, seen['odom'], 1.0)
    assert min(o.pose.pose.position.z for o in seen['odom']) > 0.4     # no fall
    last = wbc[-1]
    assert last.phase == 'idle' and last.com_margin > 0.05            # balanced, both feet
    assert len(last.support_polygon) >= 6                               # both soles
    assert 'played back' in cancel.message
    whole = [s.progress for s in seen['status'] if s.task_id == r.task_id]
    assert whole == sorted(whole), whole      # the progress never goes back, cancel included
    assert not touches, touches[:3]       # the foot came back over the box without touching it
    again = request(_obstacle(0.05, 0.15), dry_run=True)
    assert again.accepted, again.message
    # stamped with the simulated time, though the planner follows no /clock (below): wall
    # time would be 1.8e9 s off, an unset clock the whole run; what is left is how late a
    # status reaches this process (0.275 s once, the suite's pivot runs beside it)
    assert len(stamps) > 5
    assert max(abs(status - sim) for status, sim in stamps) < 1.0, stamps


def test_the_sim_the_controller_and_the_task_nodes_follow_no_clock(graph):
    """Started with ``use_sim_time`` true, neither the sim (the clock's source) nor the
    controller nor the task nodes nor their helper nodes subscribe ``/clock``: each /clock
    message woke their executors (18 % and 13 % of a core in a lockstep step-over). The task
    nodes still stamp with the simulated time (the planner: above)."""
    graph.start_all([
        NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': 'stepover'},
                 use_sim_time=True, wait_for_topics=('/clock',)),
        NodeSpec('feasibility_service', 'feasibility_server', use_sim_time=True,
                 wait_for_services=('/feasibility/check',)),
        NodeSpec('stepover_planner', 'stepover_planner', use_sim_time=True,
                 wait_for_services=('/stepover/request',)),
        NodeSpec('pivot_manager', 'pivot_manager', use_sim_time=True,
                 wait_for_services=('/pivot/request',)),
        NodeSpec('rmc_controller', 'rmc_controller', use_sim_time=True,
                 wait_for_services=('/wbc/execute',))])

    def subscribers():
        return {i.node_name for i in graph.node.get_subscriptions_info_by_topic('/clock')}
    # what use_sim_time does to a node, and the task nodes' watchdogs sampling /clock
    assert graph.spin_until(lambda: {'feasibility_server', 'stepover_planner_sampled',
                                     'pivot_manager_sampled'} <= subscribers(),
                            timeout_s=30), subscribers()
    assert not subscribers() & {'sim_bridge', 'sim_bridge_commands', 'stepover_planner',
                                'stepover_planner_client', 'pivot_manager',
                                'pivot_manager_client', 'rmc_controller'}, subscribers()


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time a process has used [s] (/proc/<pid>/stat)."""
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _running_task(graph, request, seen):
    """Start the paper's step-over and wait until it is 1 s of sim time into its run; the
    status messages with their arrival (wall) times from here on."""
    arrivals = []
    graph.node.create_subscription(TaskStatus, '/task/status', lambda m: arrivals.append(
        (time.monotonic(), m)), QOS)
    r = request(_obstacle(0.05, 0.15))
    assert r.accepted, r.message
    assert graph.spin_until(lambda: any(s.state == TaskStatus.RUNNING for s in seen['status']),
                            timeout_s=120)
    assert spin_sim_seconds(graph, seen['odom'], 1.0)
    return r, arrivals


def _process(graph, executable: str):
    return next(p for p in graph.processes if p.spec.executable == executable)


def _kill_and_wait_failed(graph, arrivals, executable: str):
    """SIGKILL the node ``executable`` and wait for the FAILED status; (its latency after
    the kill [wall s], the status)."""
    _process(graph, executable).popen.kill()
    killed = time.monotonic()
    assert graph.spin_until(lambda: any(m.state == TaskStatus.FAILED for _, m in arrivals),
                            timeout_s=60)
    when, failed = next((t, m) for t, m in arrivals if m.state == TaskStatus.FAILED)
    print(f'{executable} killed: FAILED {when - killed:.2f} s later: {failed.message}')
    return when - killed, failed


@pytest.mark.wall_clock
def test_a_dead_controller_fails_the_task_within_2_s_and_the_sim_holds(stack, tmp_path):
    """The recorder, then the controller, are SIGKILLed mid-task: the bag is readable as far
    as it goes; the step-over ends FAILED within 2 s (wall) naming the controller; the sim
    keeps stepping on its held command (counted lockstep misses) and the robot stands; a
    new request is answered on its merits, not refused as busy."""
    from hrp2_bringup.bag_replay import ReplayError, bag_info, raw_messages
    graph, request, seen = stack
    recorder = graph.start(NodeSpec('hrp2_bringup', 'recorder', use_sim_time=False,
                                    parameters={'output_dir': str(tmp_path / 'bag')}))
    sim_status = []
    graph.node.create_subscription(SimStatus, '/sim/status', sim_status.append, QOS)
    r, arrivals = _running_task(graph, request, seen)
    mcap = tmp_path / 'bag' / 'bag_0.mcap'

    def recording_joint_states():  # the recorder writes its chunk in progress every second
        try:
            topic = bag_info(mcap).topic('/joint_states')
        except (OSError, ReplayError):
            return False
        return topic is not None and topic.count > 100
    assert graph.spin_until(recording_joint_states, timeout_s=60, period_s=0.2)
    recorder.popen.kill()
    recorder.popen.wait(timeout=10)
    latency, failed = _kill_and_wait_failed(graph, arrivals, 'rmc_controller')
    assert latency < 2.0, latency
    assert 'is rmc_controller running?' in failed.message and failed.task_id == r.task_id
    # the sim steps on with the last command held, one tick per lockstep time-out, each
    # counted as a miss (that the held command is the last one: test_sim_bridge)
    misses = sim_status[-1].lockstep_misses
    assert graph.spin_until(lambda: sim_status[-1].lockstep_misses >= misses + 3,
                            timeout_s=60), (misses, sim_status[-1].lockstep_misses)
    assert sim_status[-1].running and seen['odom'][-1].pose.pose.position.z > 0.5
    again = request(_obstacle(0.05, 0.15), dry_run=True)
    assert 'busy' not in again.message, again.message
    info = bag_info(mcap)
    assert not info.complete and 'cut short' in info.problem           # SIGKILL: no summary
    assert info.topic('/joint_states').count > 100, info.format()
    assert sum(1 for _ in raw_messages(mcap)) == info.message_count


@pytest.mark.wall_clock
def test_a_dead_sim_fails_the_task_within_2_s_and_nothing_spins(stack):
    """sim_bridge is SIGKILLed mid-task: the step-over ends FAILED within 2 s (wall) naming
    the sim; the controller reports the silence and, like the planner, idles (CPU time
    measured) instead of spinning; a new request is answered with a reason, not busy."""
    graph, request, seen = stack
    r, arrivals = _running_task(graph, request, seen)
    latency, failed = _kill_and_wait_failed(graph, arrivals, 'sim_bridge')
    assert latency < 2.0, latency
    assert 'sim_bridge died or hangs' in failed.message and failed.task_id == r.task_id
    controller, planner = _process(graph, 'rmc_controller'), _process(graph, 'stepover_planner')
    assert graph.spin_until(lambda: 'state messages stopped' in controller.stderr_tail(),
                            timeout_s=30), controller.stderr_tail()
    before = {p.spec.executable: _cpu_seconds(p.popen.pid) for p in (controller, planner)}
    wall = time.monotonic()
    graph.spin_until(lambda: False, timeout_s=3.0)     # a CPU measurement window
    wall = time.monotonic() - wall
    for p in (controller, planner):
        share = (_cpu_seconds(p.popen.pid) - before[p.spec.executable]) / wall
        print(f'{p.spec.executable}: {100 * share:.1f} % of a core with the sim dead')
        assert p.alive and share < 0.15, (p.spec.executable, share)
    again = _call_after_a_kill(graph, planner, RequestStepOver.Request(
        obstacle=_obstacle(0.05, 0.15), dry_run=True))
    assert not again.accepted and again.message and 'busy' not in again.message, again.message


def _call_after_a_kill(graph, planner, request, attempts=3, timeout_s=30.0):
    """/stepover/request, sent again when no answer came, the retries from a fresh client.

    After a SIGKILL a Fast DDS request or reply can be lost (a killed process leaves its
    shared-memory ports behind; one CI run waited 60 s for an answer that a local rerun gives
    in 2 s). In one clean clone (2026-12-21) none of three requests from this process's
    client reached the planner (it logged none, idle at 2.6 % of a core): the retries go
    through a new participant (a fresh GraphClient), so that what is checked is the planner,
    not this process's transport. A planner that answers none of ``attempts`` fails, with
    its log."""
    from hrp2_bringup.graph import GraphClient
    for attempt in range(1, attempts + 1):
        client = graph if attempt == 1 else GraphClient(graph.domain_id)
        try:
            return client.call(RequestStepOver, '/stepover/request', request,
                               timeout_s=timeout_s)
        except TimeoutError as exc:
            print(f'attempt {attempt}: {exc}')
        finally:
            if client is not graph:
                client.close()
    raise AssertionError(f'stepover_planner answered none of {attempts} requests; its log:\n'
                         f'{planner.stderr_tail()}')


def test_the_stepover_action_gives_feedback_and_cancels_through_the_protocol(stack):
    """/stepover as an action: a refused goal is aborted with the refusal's reason; an
    accepted one streams the task's phases as feedback, and a cancel through the action
    protocol ends it CANCELED (balanced, feet side by side) with the planned numbers."""
    from action_msgs.msg import GoalStatus
    from hrp2_interfaces.action import StepOver
    from rclpy.action import ActionClient
    graph, request, seen = stack
    request(Obstacle(), dry_run=True)                # the planner has its first state
    client = ActionClient(graph.node, StepOver, '/stepover',
                          feedback_sub_qos_profile=FEEDBACK_QOS)   # every feedback kept
    assert client.wait_for_server(timeout_sec=30)

    def wait(future, timeout_s=120):
        assert graph.wait_future(future, timeout_s), 'no answer'
        return future.result()

    refused = wait(client.send_goal_async(StepOver.Goal(obstacle=_obstacle(0.05, 0.60))))
    outcome = wait(refused.get_result_async())
    assert outcome.status == GoalStatus.STATUS_ABORTED
    assert 'infeasible' in outcome.result.message and not outcome.result.success

    feedback = []
    handle = wait(client.send_goal_async(StepOver.Goal(obstacle=_obstacle(0.05, 0.15)),
                                         feedback_callback=lambda f: feedback.append(
                                             f.feedback)))
    assert handle.accepted
    assert graph.spin_until(lambda: len(feedback) >= 3, timeout_s=60)
    assert feedback[0].phase == 'approach' and 0.0 <= feedback[-1].progress < 0.5
    wait(handle.cancel_goal_async())
    outcome = wait(handle.get_result_async(), 240)
    assert outcome.status == GoalStatus.STATUS_CANCELED, outcome
    assert outcome.result.message == 'canceled: balanced stance'
    assert outcome.result.task_id.startswith('stepover-')
    assert 0.3 < outcome.result.step_length < 0.45 and outcome.result.min_clearance >= 0.015
    again = request(_obstacle(0.05, 0.15), dry_run=True)
    assert again.accepted, again.message


def test_stance_brings_a_foot_that_is_ahead_back_beside_the_other(stack):
    """The robot is first walked into a stance with the left foot 150 mm ahead (the stance
    plan of that stance, played backwards, sent to the controller directly); /stepover/stance
    then brings it back: the task succeeds, the sim's soles end side by side (measured from
    the recorded joints and base pose), no fall, and a step-over request is accepted again."""
    import dataclasses

    import numpy as np
    from hrp2_interfaces.srv import ExecutePlan
    from sensor_msgs.msg import JointState

    from hrp2_description.joint_names import JOINT_NAMES
    from hrp2_description.robot_model import configuration, load_pinocchio_model
    from hrp2_tasks.plan import Plan, plan_to_msg
    from hrp2_tasks.start_state import start_state_from_configuration
    from stepover_planner.planner import StepOverPlanner
    graph, request, seen = stack
    joints, wbc = [], []
    graph.collect(JointState, '/joint_states', joints)
    graph.collect(WbcState, '/wbc/state', wbc)
    model = load_pinocchio_model()

    def measured():
        graph.spin_until(lambda: len(joints) > 2, timeout_s=30)
        js, od = joints[-1], seen['odom'][-1].pose.pose
        index = {n: i for i, n in enumerate(js.name)}
        q = configuration(model, np.array([js.position[index[n]] for n in JOINT_NAMES]),
                          (od.position.x, od.position.y, od.position.z),
                          (od.orientation.x, od.orientation.y, od.orientation.z,
                           od.orientation.w))
        return start_state_from_configuration(q)
    start = measured()
    ahead = dataclasses.replace(
        start, left_sole=start.left_sole + np.r_[0.15, np.zeros(6)],
        com=start.com + np.r_[0.075, 0.0, 0.0], waist=start.waist + np.r_[0.075, np.zeros(6)])
    back = StepOverPlanner().stance_plan(ahead, None, 'back')
    forward = Plan(task_id='forward', dt=back.dt, com=back.com[::-1], waist=back.waist[::-1],
                   left_foot=back.left_foot[::-1], right_foot=back.right_foot[::-1],
                   support=back.support[::-1], phase=back.phase[::-1])
    for _ in range(20):      # the controller may not have its first robot state yet
        answer = graph.call(ExecutePlan, '/wbc/execute', ExecutePlan.Request(
            plan=plan_to_msg(forward)))
        if answer.accepted or 'received yet' not in answer.message:
            break
        graph.spin_until(lambda: False, timeout_s=0.5)
    assert answer.accepted, answer.message
    assert graph.spin_until(lambda: wbc and wbc[-1].task_id == 'forward', timeout_s=60)
    assert graph.spin_until(lambda: wbc[-1].phase == 'idle', timeout_s=240)
    apart = measured()
    assert apart.left_sole[0] - apart.right_sole[0] > 0.12        # the left foot is ahead
    refused = request(Obstacle(), dry_run=True)
    assert not refused.accepted and 'side by side' in refused.message
    r = graph.call(Trigger, '/stepover/stance', Trigger.Request(), timeout_s=30)
    assert r.success, r.message
    assert graph.spin_until(lambda: any(s.state == TaskStatus.SUCCEEDED and
                                        s.task_id.startswith('stance-')
                                        for s in seen['status']), timeout_s=240)
    assert spin_sim_seconds(graph, seen['odom'], 1.0)
    together = measured()
    assert abs(together.left_sole[0] - together.right_sole[0]) < 0.01
    assert abs(together.left_sole[1] - start.left_sole[1]) < 0.01  # its own lane
    assert min(o.pose.pose.position.z for o in seen['odom']) > 0.4     # no fall
    again = request(Obstacle(), dry_run=True)
    assert again.accepted, again.message
    busy_free = graph.call(Trigger, '/stepover/stance', Trigger.Request(), timeout_s=30)
    assert not busy_free.success and 'already side by side' in busy_free.message


# these two last in the module: their shared stack lives until the module ends
@pytest.mark.parametrize('obstacle, match', [
    (_obstacle(0.05, 0.60), r'infeasible.*h_max for this depth is 21\d'),   # database says no
    # feasible in the database (h_max 216.9 mm; not promised, above h_max - 10 mm), but for
    # every step the swing thigh passes the horizontal where the path arches between f2 and
    # f3 (or the legs come too near the box): the planner says no, naming the steps and the
    # numbers (the README's envelope)
    (_obstacle(0.05, 0.21), r'no safe quasi-static step-over for 50 x 210 mm \(steps \d+ to '
                            r'\d+ mm tried\).*(\d+ mm from the obstacle|outside the limits)'),
    (_obstacle(float('nan'), 0.15), 'positive numbers'),
    (_obstacle(-0.05, 0.15), 'positive numbers'),
    (_obstacle(0.05, 0.15, x=-1.0), 'behind'),
    # plannable, but not the 50 x 150 mm box the sim has: no plan for another world runs
    (_obstacle(0.05, 0.12), r'requested obstacle, 50 x 120 x 600 mm .* is not the one in the '
                            r'scene, 50 x 150 x 600 mm'),
])
def test_refusals_say_why_and_nothing_moves(shared_stack, obstacle, match):
    import re
    graph, request, seen = shared_stack
    before = _base(seen)
    r = request(obstacle)
    assert not r.accepted
    assert re.search(match, r.message), r.message
    assert spin_sim_seconds(graph, seen['odom'], 1.0)
    assert math.dist(before, _base(seen)) < 0.002


def test_fuzzed_requests_and_cancels_are_answered_and_nothing_moves(shared_stack):
    """Random /stepover/request (and /stepover/cancel while idle): every one answered by the
    planner's own checks, never an exception; only dry runs are accepted, with finite
    numbers and a box with positive sizes; no task starts, the base has not moved."""
    graph, request, seen = shared_stack
    assert request(Obstacle(), dry_run=True).accepted     # the planner has its first state
    before = _base(seen)
    counts = {'requests': 0, 'dry runs accepted': 0, 'refused': 0, 'cancels': 0}
    reasons = {}

    @FUZZ
    @given(example=_stepover_requests())
    @hypothesis_example(example=(RequestStepOver.Request(obstacle=_obstacle(0.05, 0.15),
                                                         dry_run=True), True))
    def fuzz(example):
        req, cancel_too = example
        r = graph.call(RequestStepOver, '/stepover/request', req, timeout_s=60)
        counts['requests'] += 1
        assert r.message and not internal_error(r.message), r.message
        if r.accepted:
            counts['dry runs accepted'] += 1
            assert req.dry_run and r.message.startswith('dry run'), r.message
            o = req.obstacle
            if o.depth or o.height or o.width:
                assert all(math.isfinite(v) and v > 0 for v in (o.depth, o.height, o.width))
            assert all(math.isfinite(v) for v in (r.step_length, r.obstacle_distance,
                                                  r.min_clearance, r.duration))
        else:
            counts['refused'] += 1
            key = ' '.join(r.message.split()[:3])
            reasons[key] = reasons.get(key, 0) + 1
        if cancel_too:
            c = graph.call(Trigger, '/stepover/cancel', Trigger.Request(), timeout_s=10)
            counts['cancels'] += 1
            assert not c.success and 'no step-over is running' in c.message, c.message
    fuzz()
    assert counts['requests'] >= EXAMPLES
    assert counts['dry runs accepted'] > 0 and counts['refused'] > 0, counts
    assert spin_sim_seconds(graph, seen['odom'], 1.0)
    assert math.dist(before, _base(seen)) < 0.002
    assert not [s for s in seen['status'] if s.state == TaskStatus.RUNNING]
    print(f'/stepover/request fuzzing: {counts}; refusals by their first words: '
          f'{sorted(reasons.items(), key=lambda kv: -kv[1])}')
