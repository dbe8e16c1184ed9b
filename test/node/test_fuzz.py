"""Property-based fuzzing of the real nodes (issue #12 item 2): hundreds of random and
malformed requests per entry point, each answered with a refusal or a sane answer; the node
is still alive and answers a good request afterwards, and the robot has not moved.

Here: /feasibility/check, /wbc/execute, /joint_commands and /sim/reset. The task requests
and cancels are fuzzed with their nodes' other tests (test_stepover_planner_node,
test_pivot_manager_node), on the stacks those already start.
"""

import math

import numpy as np
import pytest
from fuzzing import ANY_FLOAT, EXAMPLES, FUZZ, internal_error, quaternions
from hrp2_bringup.graph import NodeSpec
from hrp2_description.joint_names import JOINT_NAMES
from hrp2_interfaces.msg import SimStatus, WbcState, WholeBodyPlan
from hrp2_interfaces.srv import CheckFeasibility, ExecutePlan, ResetSim
from hypothesis import example, given
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from sim_time import spin_sim_seconds

QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


def test_feasibility_check_answers_every_input(graph):
    """Any two float64 (NaN, inf, negative, huge, in range): an answer, never a crash;
    ``feasible`` only for a finite box the database covers, with finite numbers."""
    proc = graph.start(NodeSpec('feasibility_service', 'feasibility_server',
                                wait_for_services=('/feasibility/check',)))
    tried = []

    @FUZZ
    @given(depth=st.one_of(ANY_FLOAT, st.floats(0.0, 0.3)),
           height=st.one_of(ANY_FLOAT, st.floats(0.0, 0.3)))
    def check(depth, height):
        r = graph.call(CheckFeasibility, '/feasibility/check',
                       CheckFeasibility.Request(depth=depth, height=height), timeout_s=10.0)
        tried.append((depth, height))
        assert r.message
        if r.feasible:
            assert math.isfinite(depth) and math.isfinite(height) and 0.0 <= depth <= 0.3
            assert 0.0 < height <= r.max_height_for_depth
            assert all(math.isfinite(v) for v in (r.step_length_vo1, r.step_length_vo2,
                                                  r.waist_z_vo1, r.waist_z_vo2))
    check()
    assert len(tried) >= EXAMPLES
    print(f'/feasibility/check: {len(tried)} requests answered')
    assert proc.alive
    good = graph.call(CheckFeasibility, '/feasibility/check',
                      CheckFeasibility.Request(depth=0.05, height=0.15))
    assert good.feasible, good.message


def _plan_strategy():
    """WholeBodyPlans of random, mostly inconsistent, contents: sample counts, array lengths
    that disagree, NaN/inf/huge values, unknown support codes, flags without hands, posture
    joints that are unknown or legs with postures of any length."""
    n = st.integers(0, 40)
    floats = st.lists(ANY_FLOAT, max_size=300)

    @st.composite
    def plan(draw):
        k = draw(n)
        msg = WholeBodyPlan(task_id=draw(st.text(max_size=20)),
                            dt=draw(st.one_of(st.just(0.005), ANY_FLOAT)))
        for name, width in (('com', 3), ('waist', 7), ('left_foot', 7), ('right_foot', 7),
                            ('left_hand', 7), ('right_hand', 7)):
            if draw(st.booleans()):          # the right length, random values
                setattr(msg, name, draw(st.lists(ANY_FLOAT, min_size=k * width,
                                                 max_size=k * width)))
            else:                            # any length
                setattr(msg, name, draw(floats))
        msg.support = draw(st.one_of(st.lists(st.integers(0, 255), min_size=k, max_size=k),
                                     st.lists(st.integers(0, 255), max_size=60)))
        msg.hands_active = draw(st.lists(st.booleans(), max_size=60))
        msg.impedance_enabled = draw(st.lists(st.booleans(), max_size=60))
        for name in ('impedance_force', 'impedance_mass', 'impedance_damping'):
            setattr(msg, name, draw(st.lists(ANY_FLOAT, max_size=60)))
        msg.phase = draw(st.lists(st.text(max_size=8), max_size=60))
        msg.posture_joints = draw(st.lists(st.one_of(
            st.sampled_from(('chest_pitch', 'l_shoulder_pitch', 'l_knee')),
            st.text(max_size=8)), max_size=3))
        msg.posture = draw(st.one_of(floats, st.lists(
            ANY_FLOAT, min_size=k * len(msg.posture_joints),
            max_size=k * len(msg.posture_joints))))
        return msg
    return plan()


@pytest.fixture(scope='module')
def robot(tmp_path_factory):
    """sim_bridge (stand) and rmc_controller, shared by the tests in which the robot must not
    move, then by the reset fuzzing (last): (graph, controller, sim, seen)."""
    from hrp2_bringup.graph import Graph
    graph = Graph(tmp_path_factory.mktemp('fuzz') / 'logs', use_sim_time=False)
    sim = graph.start(NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': 'stand'},
                               wait_for_topics=('/joint_states',),
                               wait_for_services=('/sim/reset',)))
    controller = graph.start(NodeSpec('rmc_controller', 'rmc_controller',
                                      wait_for_services=('/wbc/execute',),
                                      wait_for_topics=('/joint_commands',)))
    seen = {'joints': [], 'status': [], 'wbc': [], 'odom': []}
    for kind, name, topic in ((JointState, 'joints', '/joint_states'),
                              (SimStatus, 'status', '/sim/status'),
                              (WbcState, 'wbc', '/wbc/state'), (Odometry, 'odom', '/odom')):
        graph.collect(kind, topic, seen[name])
    assert graph.spin_until(lambda: len(seen['joints']) > 100, timeout_s=60)
    yield graph, controller, sim, seen
    graph.stop()


def test_wbc_execute_refuses_every_malformed_plan_and_nothing_moves(robot):
    """Random plans against the real controller in the loop with the sim: every one is
    answered (a refusal with its reason; none of them starts where the robot is), the
    controller keeps running, and the robot's joints stay where they were."""
    graph, controller, _, seen = robot
    joints = seen['joints']
    before = np.array(joints[-1].position)
    answers = []

    @FUZZ
    @given(plan=_plan_strategy(), replace=st.booleans(), replace_from=ANY_FLOAT)
    def execute(plan, replace, replace_from):
        r = graph.call(ExecutePlan, '/wbc/execute',
                       ExecutePlan.Request(plan=plan, replace=replace,
                                           replace_from=replace_from), timeout_s=10.0)
        answers.append(r)
        assert not r.accepted, r.message
        assert r.message.startswith('plan refused'), r.message
    execute()
    assert len(answers) >= EXAMPLES
    assert spin_sim_seconds(graph, joints, 1.0)
    assert controller.alive
    after = np.array(joints[-1].position)
    assert np.max(np.abs(after - before)) < 0.01, np.max(np.abs(after - before))
    kinds = {}
    for a in answers:
        words = a.message.split(':', 1)[1].split()
        key = ' '.join(w for w in words[:4] if not any(c.isdigit() for c in w))
        kinds[key] = kinds.get(key, 0) + 1
    print(f'/wbc/execute: {len(answers)} plans refused, by reason: '
          f'{sorted(kinds.items(), key=lambda kv: -kv[1])}')


@st.composite
def _bad_commands(draw):
    """JointStates the sim must reject, each with at least one defect: unknown names, a
    length that disagrees, a NaN/inf target, or nothing at all."""
    defect = draw(st.sampled_from(['unknown', 'length', 'non_finite', 'empty']))
    names = draw(st.lists(st.sampled_from(JOINT_NAMES), min_size=1, max_size=40))
    if defect == 'empty':
        return JointState(), defect
    values = draw(st.lists(st.floats(-3.0, 3.0), min_size=len(names), max_size=len(names)))
    if defect == 'unknown':
        names[draw(st.integers(0, len(names) - 1))] = draw(
            st.text(min_size=1, max_size=12).filter(lambda n: n not in JOINT_NAMES))
    elif defect == 'length':
        values = values + [0.0] if draw(st.booleans()) or len(values) == 1 else values[:-1]
    else:
        values[draw(st.integers(0, len(values) - 1))] = draw(
            st.sampled_from([math.nan, math.inf, -math.inf]))
    return JointState(name=names, position=values), defect


def test_joint_commands_the_sim_rejects_are_counted_and_move_nothing(robot):
    """Malformed /joint_commands from a second publisher while the controller drives the
    robot: /sim/status counts every one as rejected, none of them moves a joint (the
    controller's commands hold the half-sitting posture) and the sim keeps stepping."""
    graph, controller, sim, seen = robot
    pub = graph.node.create_publisher(JointState, '/joint_commands', QOS)
    assert graph.spin_until(lambda: pub.get_subscription_count() > 0, timeout_s=30)
    assert graph.spin_until(lambda: bool(seen['status']), timeout_s=30)
    rejected_before = seen['status'][-1].rejected_commands
    before = np.array(seen['joints'][-1].position)
    sent = {}

    @FUZZ
    @given(command=_bad_commands())
    def publish(command):
        msg, defect = command
        pub.publish(msg)
        sent[defect] = sent.get(defect, 0) + 1
        graph.spin_until(lambda: False, timeout_s=0.002)
    publish()
    total = sum(sent.values())
    assert total >= EXAMPLES
    counted = graph.spin_until(
        lambda: seen['status'][-1].rejected_commands - rejected_before >= total, timeout_s=30)
    assert counted, (seen['status'][-1].rejected_commands - rejected_before, total)
    assert seen['status'][-1].rejected_commands - rejected_before == total
    assert spin_sim_seconds(graph, seen['joints'], 1.0)
    after = np.array(seen['joints'][-1].position)
    assert np.max(np.abs(after - before)) < 0.01, np.max(np.abs(after - before))
    assert sim.alive and controller.alive and seen['status'][-1].running
    graph.node.destroy_publisher(pub)
    print(f'/joint_commands: {total} malformed commands rejected and counted, by defect: '
          f'{sent}')


@st.composite
def _reset_requests(draw):
    r = ResetSim.Request(scenario=draw(st.one_of(
        st.sampled_from(['stand', 'stepover', 'pivot', '', 'Stand', 'dance', 'pivot ']),
        st.text(max_size=12))))
    size = st.one_of(ANY_FLOAT, st.floats(0.0, 1.5), st.just(0.0))
    place = st.one_of(ANY_FLOAT, st.floats(-1.0, 3.0), st.just(0.0))
    o = r.obstacle
    o.depth, o.height, o.width = draw(size), draw(size), draw(size)
    o.pose.position.x, o.pose.position.y = draw(place), draw(place)
    (o.pose.orientation.x, o.pose.orientation.y, o.pose.orientation.z,
     o.pose.orientation.w) = draw(quaternions())
    r.object_size.x, r.object_size.y, r.object_size.z = draw(size), draw(size), draw(size)
    r.object_mass = draw(st.one_of(ANY_FLOAT, st.floats(0.0, 100.0)))
    p = r.object_pose
    p.position.x, p.position.y = draw(place), draw(place)
    (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) = draw(quaternions())
    return r


def _good_obstacle_reset():
    r = ResetSim.Request(scenario='stepover')
    r.obstacle.depth, r.obstacle.height, r.obstacle.width = 0.08, 0.12, 0.5
    r.obstacle.pose.position.x = 0.5
    r.obstacle.pose.orientation.w = 1.0
    return r


def _finite(*values) -> bool:
    return all(math.isfinite(v) for v in values)


def test_sim_reset_answers_every_request_and_a_good_one_brings_the_graph_back(robot):
    """Random /sim/reset requests (unknown scenarios, NaN/inf/huge/negative sizes, masses,
    positions over the robot's feet, tilted or zero quaternions): every one answered by the
    sim's own checks (never an exception), none accepted with a value that is not finite or
    not positive, the sim never diverges, the world is the last accepted scenario; then a
    good reset to 'stand': the sim runs, the controller restarts from t = 0 and holds the
    robot up. Last in the module: it changes the world."""
    graph, controller, sim, seen = robot
    answers = {'reset': 0, 'refused': 0}
    last = {'scenario': 'stand'}

    @FUZZ
    @given(request=_reset_requests())
    @example(request=ResetSim.Request(scenario='stand'))         # valid ones, whatever the
    @example(request=_good_obstacle_reset())                     # random draw brings
    @example(request=ResetSim.Request(scenario='pivot', object_mass=4.0))
    def reset(request):
        r = graph.call(ResetSim, '/sim/reset', request, timeout_s=30.0)
        assert r.message and not internal_error(r.message), r.message
        if not r.success:
            answers['refused'] += 1
            return
        answers['reset'] += 1
        last['scenario'] = request.scenario
        assert request.scenario in ('stand', 'stepover', 'pivot'), r.message
        o, size, p = request.obstacle, request.object_size, request.object_pose
        if request.scenario == 'stepover' and (o.depth or o.height or o.width):
            assert _finite(o.depth, o.height, o.width, o.pose.position.x, o.pose.position.y)
            assert o.depth > 0 and o.height > 0 and o.width >= 0, o
        if request.scenario == 'pivot':
            assert _finite(size.x, size.y, size.z, request.object_mass, p.position.x,
                           p.position.y), request
            assert min(size.x, size.y, size.z, request.object_mass) >= 0, request
    reset()
    assert sum(answers.values()) >= EXAMPLES
    assert answers['reset'] >= 3 and answers['refused'] > 0, answers
    assert sim.alive and controller.alive
    assert graph.spin_until(lambda: seen['status'][-1].scenario == last['scenario'],
                            timeout_s=30), (seen['status'][-1].scenario, last)
    assert all(s.running for s in seen['status']), 'a scene the sim accepted diverged'
    good = graph.call(ResetSim, '/sim/reset', ResetSim.Request(scenario='stand'))
    assert good.success, good.message
    n = len(seen['wbc'])
    assert graph.spin_until(lambda: len(seen['wbc']) > n + 100, timeout_s=60)
    assert spin_sim_seconds(graph, seen['odom'], 1.0)
    assert seen['status'][-1].running and seen['status'][-1].scenario == 'stand'
    assert seen['odom'][-1].pose.pose.position.z > 0.6          # standing
    print(f'/sim/reset: {sum(answers.values())} requests: {answers}')
