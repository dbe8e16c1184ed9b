"""Property-based fuzzing of the real nodes (issue #12 item 2): hundreds of random and
malformed requests per entry point, each answered with a refusal or a sane answer; the node
is still alive and answers a good request afterwards, and the robot has not moved.

Hypothesis runs derandomized (the same examples every run) so that a failure reproduces.
"""

import math

import numpy as np
from hrp2_bringup.graph import NodeSpec
from hrp2_interfaces.msg import WholeBodyPlan
from hrp2_interfaces.srv import CheckFeasibility, ExecutePlan
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

EXAMPLES = 250
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
                suppress_health_check=list(HealthCheck))
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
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
    assert len(tried) >= 200
    assert proc.alive
    good = graph.call(CheckFeasibility, '/feasibility/check',
                      CheckFeasibility.Request(depth=0.05, height=0.15))
    assert good.feasible, good.message


def _plan_strategy():
    """WholeBodyPlans of random, mostly inconsistent, contents: sample counts, array lengths
    that disagree, NaN/inf/huge values, unknown support codes, flags without hands."""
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
        return msg
    return plan()


def test_wbc_execute_refuses_every_malformed_plan_and_nothing_moves(graph):
    """Random plans against the real controller in the loop with the sim: every one is
    answered (a refusal with its reason; none of them starts where the robot is), the
    controller keeps running, and the robot's joints stay where they were."""
    graph.start(NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': 'stand'},
                         wait_for_topics=('/joint_states',),
                         wait_for_services=('/sim/reset',)))
    controller = graph.start(NodeSpec('rmc_controller', 'rmc_controller',
                                      wait_for_services=('/wbc/execute',),
                                      wait_for_topics=('/joint_commands',)))
    joints = []
    graph.node.create_subscription(JointState, '/joint_states', joints.append, QOS)
    assert graph.spin_until(lambda: len(joints) > 100, timeout_s=60)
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
    assert len(answers) >= 200
    graph.spin_until(lambda: False, timeout_s=1.0)
    assert controller.alive
    after = np.array(joints[-1].position)
    assert np.max(np.abs(after - before)) < 0.01, np.max(np.abs(after - before))
    kinds = {}
    for a in answers:
        words = a.message.split(':', 1)[1].split()
        key = ' '.join(w for w in words[:4] if not any(c.isdigit() for c in w))
        kinds[key] = kinds.get(key, 0) + 1
    print(f'{len(answers)} plans refused, by reason: '
          f'{sorted(kinds.items(), key=lambda kv: -kv[1])}')
