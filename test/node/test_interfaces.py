"""Two processes exchange hrp2_interfaces service calls and topic messages over Fast DDS."""

import sys

from hrp2_bringup.graph import NodeSpec
from hrp2_interfaces.msg import WholeBodyPlan
from hrp2_interfaces.srv import CheckFeasibility
from sensor_msgs.msg import JointState

from conftest import HELPERS

PEER = NodeSpec('test', 'peer', command=(sys.executable, str(HELPERS / 'peer_node.py')),
                wait_for_services=('/peer/check',),
                wait_for_topics=('/peer/plan_out', '/peer/joints_out'))


def test_service_call_crosses_processes(graph):
    graph.start(PEER)
    for depth, height in [(0.05, 0.15), (0.3, 0.01), (0.123456789, 0.987654321)]:
        resp = graph.call(CheckFeasibility, '/peer/check',
                          CheckFeasibility.Request(depth=depth, height=height))
        assert resp.feasible is (depth < height)
        assert resp.max_height_for_depth == depth
        assert resp.max_depth_for_height == height
        assert resp.message == f'echo {depth:.3f} {height:.3f}'


def _plan(n: int) -> WholeBodyPlan:
    plan = WholeBodyPlan(task_id='t-42', dt=0.005)
    plan.com = [v for i in range(n) for v in (0.01 * i, -0.002 * i, 0.8)]
    plan.waist = [v for i in range(n) for v in (0.001 * i, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)]
    plan.support = [i % 3 for i in range(n)]
    plan.impedance_enabled = [bool(i % 2) for i in range(n)]
    plan.impedance_force = [25.0 + i for i in range(n)]
    plan.phase = [f'p{i}' for i in range(n)]
    return plan


def test_topics_of_custom_and_standard_types_echo(graph):
    graph.start(PEER)
    got = {}
    graph.node.create_subscription(WholeBodyPlan, '/peer/plan_out',
                                   lambda m: got.setdefault('plan', m), 10)
    graph.node.create_subscription(JointState, '/peer/joints_out',
                                   lambda m: got.setdefault('joints', m), 10)
    plan_pub = graph.node.create_publisher(WholeBodyPlan, '/peer/plan_in', 10)
    joint_pub = graph.node.create_publisher(JointState, '/peer/joints_in', 10)
    plan = _plan(50)
    joints = JointState(name=[f'j{i}' for i in range(30)],
                        position=[0.1 * i for i in range(30)],
                        velocity=[-0.2 * i for i in range(30)])
    joints.header.frame_id = 'world'

    def publish_and_check():
        plan_pub.publish(plan)
        joint_pub.publish(joints)
        return len(got) == 2
    assert graph.spin_until(publish_and_check, timeout_s=20.0, period_s=0.1), got.keys()
    echoed = got['plan']
    assert echoed.task_id == plan.task_id and echoed.dt == plan.dt
    assert list(echoed.com) == list(plan.com) and len(echoed.com) == 3 * 50
    assert list(echoed.waist) == list(plan.waist)
    assert list(echoed.waist[6::7]) == [1.0] * 50          # every sample's quaternion w
    assert list(echoed.support) == list(plan.support)
    assert list(echoed.impedance_enabled) == list(plan.impedance_enabled)
    assert list(echoed.impedance_force) == list(plan.impedance_force)
    assert list(echoed.phase) == list(plan.phase)
    j = got['joints']
    assert list(j.name) == list(joints.name)
    assert list(j.position) == list(joints.position)
    assert list(j.velocity) == list(joints.velocity)
    assert j.header.frame_id == 'world'
