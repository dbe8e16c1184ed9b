"""pivot_manager as a real process with sim_bridge and rmc_controller: dry run numbers,
refusals with the valid range, nothing moves; the action and its cancel; fuzzing."""

import math

import numpy as np
import pytest
from fuzzing import ANY_FLOAT, BAD_FLOAT, EXAMPLES, FUZZ, internal_error
from hrp2_bringup.graph import NodeSpec
from hrp2_interfaces.msg import WbcState
from hrp2_interfaces.srv import RequestPivot
from hypothesis import example, given, settings
from hypothesis import strategies as st
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from sim_time import spin_sim_seconds
from std_srvs.srv import Trigger

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
FEEDBACK_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)  # all kept
DEG = math.pi / 180.0
BUSY_EXAMPLES = 40      # random requests while a pivot runs


def _start(graph):
    graph.start_all([
        NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': 'pivot'},
                 wait_for_topics=('/joint_states',), wait_for_services=('/sim/reset',)),
        NodeSpec('rmc_controller', 'rmc_controller', wait_for_services=('/wbc/execute',)),
        NodeSpec('pivot_manager', 'pivot_manager', wait_for_services=('/pivot/request',))])
    joints = []
    graph.collect(JointState, '/joint_states', joints)
    assert graph.spin_until(lambda: len(joints) > 50, timeout_s=60)
    # the controller in the loop: a plan sent before is refused (no robot state yet)
    assert graph.wait_for_message(WbcState, '/wbc/state', timeout_s=60)
    return graph, joints


@pytest.fixture
def pivot_graph(graph):
    return _start(graph)


@pytest.fixture(scope='module')
def still_pivot_graph(tmp_path_factory):
    """One stack for the tests in which nothing moves (dry runs, refusals, fuzzing)."""
    from hrp2_bringup.graph import Graph
    g = Graph(tmp_path_factory.mktemp('pivot_still') / 'logs', use_sim_time=False)
    yield _start(g)
    g.stop()


@st.composite
def _pivot_requests(draw):
    """Any values (NaN/inf/negative/huge, zeros for the defaults, in range), dry runs or not;
    a request that is not a dry run always has a rotation no range accepts, so that none can
    start the robot (a pivot is not what the fuzzing is about)."""
    angle = st.one_of(ANY_FLOAT, st.floats(-0.2, 1.0), st.just(0.0))
    dry_run = draw(st.booleans())
    return RequestPivot.Request(
        sequences=draw(st.one_of(st.integers(0, 2 ** 32 - 1), st.integers(0, 3))),
        rotation_angle=draw(angle if dry_run else BAD_FLOAT),
        inclination_angle=draw(angle), axis_angle=draw(angle),
        step_trigger_distance=draw(st.one_of(ANY_FLOAT, st.floats(-0.1, 0.3))),
        grasp_height=draw(st.one_of(ANY_FLOAT, st.floats(0.0, 1.5))),
        grasp_force=draw(st.one_of(ANY_FLOAT, st.floats(-10.0, 200.0))),
        start_time=draw(st.one_of(ANY_FLOAT, st.floats(-1.0, 100.0), st.just(0.0))),
        dry_run=dry_run)


def _call(graph, **fields):
    for _ in range(20):
        r = graph.call(RequestPivot, '/pivot/request', RequestPivot.Request(**fields),
                       timeout_s=60)
        if 'received yet' not in r.message and 'no box is perceived' not in r.message:
            return r
        graph.spin_until(lambda: False, timeout_s=0.5)
    return r


# first: the stack of the tests below, in which nothing moves, lives until the module ends
def test_cancel_mid_sequence_puts_the_box_down_and_ends_balanced(pivot_graph):
    """The /pivot action, canceled through the action protocol during the first incline:
    feedback follows the phases; that sequence ends with the box flat, the hands release
    it, the goal ends CANCELED; the box stands (sim pose), the robot balanced, and the
    result's measured displacement is the box's own (sim pose, start to end)."""
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped
    from hrp2_interfaces.action import Pivot
    from hrp2_interfaces.msg import TaskStatus
    from rclpy.action import ActionClient

    from hrp2_description.quaternion import quat_xyzw_to_matrix, quat_xyzw_yaw
    graph, joints = pivot_graph
    seen = {'status': [], 'box': [], 'wbc': [], 'feedback': []}
    graph.collect(TaskStatus, '/task/status', seen['status'])
    graph.collect(PoseStamped, '/scene/object', seen['box'])
    graph.collect(WbcState, '/wbc/state', seen['wbc'])
    _call(graph, dry_run=True)                       # the manager has its first state
    # every feedback kept until taken: a stall of this process longer than 10 feedbacks
    # (about a second of wall time) lost the whole 'reach' phase once in a loaded suite
    client = ActionClient(graph.node, Pivot, '/pivot', feedback_sub_qos_profile=FEEDBACK_QOS)
    assert client.wait_for_server(timeout_sec=30)
    sent = client.send_goal_async(Pivot.Goal(sequences=2), feedback_callback=lambda f:
                                  seen['feedback'].append(f.feedback))
    assert graph.wait_future(sent, 60) and sent.result().accepted
    handle = sent.result()
    busy = []

    @settings(FUZZ, max_examples=BUSY_EXAMPLES)
    @given(request=_pivot_requests())
    def while_busy(request):          # any request at all while a pivot runs: busy
        answer = graph.call(RequestPivot, '/pivot/request', request, timeout_s=30)
        busy.append(answer)
        assert not answer.accepted and 'busy' in answer.message, answer.message
    while_busy()
    assert len(busy) == BUSY_EXAMPLES
    assert graph.spin_until(lambda: any(f.phase == 'incline' for f in seen['feedback']),
                            timeout_s=300)
    box0 = seen['box'][0].pose
    canceling = handle.cancel_goal_async()
    assert graph.wait_future(canceling, 30) and canceling.result().goals_canceling
    result = handle.get_result_async()
    assert graph.wait_future(result, 300)
    outcome = result.result()
    assert outcome.status == GoalStatus.STATUS_CANCELED, outcome
    assert outcome.result.task_id.startswith('pivot-') and outcome.result.duration > 20.0
    phases = [s.phase for s in seen['status']]
    assert 'release' in phases and 'incline' in phases
    entered = [b for a, b in zip([''] + phases, phases) if b != a]
    assert entered.count('incline') == 1          # no second sequence after the cancel
    fed = [f.phase for f in seen['feedback']]
    assert fed.index('stance') < fed.index('reach') < fed.index('incline')
    assert spin_sim_seconds(graph, joints, 1.0)
    box1 = seen['box'][-1].pose
    q = box1.orientation
    tilt = math.degrees(math.acos(quat_xyzw_to_matrix([q.x, q.y, q.z, q.w])[2, 2]))
    assert tilt < 2.0, tilt                       # the box stands flat, measured in the sim
    moved = outcome.result.object_displacement
    assert moved.x == pytest.approx(box1.position.x - box0.position.x, abs=0.002)
    assert moved.y == pytest.approx(box1.position.y - box0.position.y, abs=0.002)
    yaw = [quat_xyzw_yaw((p.orientation.x, p.orientation.y, p.orientation.z,
                          p.orientation.w)) for p in (box0, box1)]
    assert moved.theta == pytest.approx(yaw[1] - yaw[0], abs=0.005)
    last = seen['wbc'][-1]
    assert last.phase == 'idle' and last.com_margin > 0.05   # balanced on both feet


def test_dry_run_and_refusals_leave_the_robot_still(still_pivot_graph):
    graph, joints = still_pivot_graph
    before = np.array(joints[-1].position)
    dry = _call(graph, dry_run=True)
    assert dry.accepted, dry.message
    # the paper's two sequences: rotation by -15 then +15 deg about the near corners of the
    # 0.35 x 0.20 box: 90.6 mm forward (closed form, see test_pivot_geometry)
    assert dry.predicted_displacement == pytest.approx(0.0906, abs=1e-3)
    assert dry.duration > 20.0
    for fields, words in (({'rotation_angle': 60 * DEG}, 'rotation angle 60.0 deg; valid'),
                          ({'inclination_angle': float('nan')}, 'finite'),
                          ({'inclination_angle': 30 * DEG}, 'inclination 30.0 deg; valid'),
                          ({'grasp_height': 2.0}, 'grasp height 2.000 m; valid'),
                          ({'grasp_force': 400.0}, 'grasp force 400.0 N; valid'),
                          ({'start_time': -1.0}, 'start_time -1.0 s; valid'),
                          ({'start_time': 1e6}, 'start_time 1000000.0 s; valid'),
                          ({'start_time': float('nan')}, 'start_time nan s; valid')):
        r = _call(graph, **fields)
        assert not r.accepted, fields
        assert words in r.message, (fields, r.message)
    assert spin_sim_seconds(graph, joints, 1.0)
    after = np.array(joints[-1].position)
    assert np.max(np.abs(after - before)) < 0.01


def test_fuzzed_requests_and_cancels_are_answered_and_nothing_moves(still_pivot_graph):
    """Random /pivot/request (and /pivot/cancel while idle): every one answered by the
    manager's own checks, never an exception; only dry runs are accepted, with finite
    numbers; no joint moves."""
    graph, joints = still_pivot_graph
    assert _call(graph, dry_run=True).accepted       # the manager has its first state
    before = np.array(joints[-1].position)
    counts = {'requests': 0, 'dry runs accepted': 0, 'refused': 0, 'cancels': 0}
    reasons = {}

    @FUZZ
    @given(request=_pivot_requests(), cancel_too=st.booleans())
    @example(request=RequestPivot.Request(sequences=1, dry_run=True), cancel_too=True)
    def fuzz(request, cancel_too):
        r = graph.call(RequestPivot, '/pivot/request', request, timeout_s=60)
        counts['requests'] += 1
        assert r.message and not internal_error(r.message), r.message
        if r.accepted:
            counts['dry runs accepted'] += 1
            assert request.dry_run and r.message.startswith('dry run'), r.message
            assert math.isfinite(r.predicted_displacement) and r.duration > 0.0
        else:
            counts['refused'] += 1
            key = ' '.join(r.message.split()[:2])
            reasons[key] = reasons.get(key, 0) + 1
        if cancel_too:
            c = graph.call(Trigger, '/pivot/cancel', Trigger.Request(), timeout_s=10)
            counts['cancels'] += 1
            assert not c.success and 'no pivot is running' in c.message, c.message
    fuzz()
    assert counts['requests'] >= EXAMPLES
    assert counts['dry runs accepted'] > 0 and counts['refused'] > 0, counts
    assert spin_sim_seconds(graph, joints, 1.0)
    after = np.array(joints[-1].position)
    assert np.max(np.abs(after - before)) < 0.01
    print(f'/pivot/request fuzzing: {counts}; refusals by their first words: '
          f'{sorted(reasons.items(), key=lambda kv: -kv[1])}')
