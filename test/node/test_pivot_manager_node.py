"""pivot_manager as a real process with sim_bridge and rmc_controller: dry run numbers,
refusals with the valid range, nothing moves."""

import math

import numpy as np
import pytest
from hrp2_bringup.graph import NodeSpec
from hrp2_interfaces.srv import RequestPivot
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
DEG = math.pi / 180.0


@pytest.fixture
def pivot_graph(graph):
    graph.start(NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': 'pivot'},
                         wait_for_topics=('/joint_states',), wait_for_services=('/sim/reset',)))
    graph.start(NodeSpec('rmc_controller', 'rmc_controller', wait_for_services=('/wbc/execute',)))
    graph.start(NodeSpec('pivot_manager', 'pivot_manager', wait_for_services=('/pivot/request',)))
    joints = []
    graph.node.create_subscription(JointState, '/joint_states', joints.append, QOS)
    assert graph.spin_until(lambda: len(joints) > 50, timeout_s=60)
    return graph, joints


def _call(graph, **fields):
    for _ in range(20):
        r = graph.call(RequestPivot, '/pivot/request', RequestPivot.Request(**fields),
                       timeout_s=60)
        if 'received yet' not in r.message and 'no box is perceived' not in r.message:
            return r
        graph.spin_until(lambda: False, timeout_s=0.5)
    return r


def test_dry_run_and_refusals_leave_the_robot_still(pivot_graph):
    graph, joints = pivot_graph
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
                          ({'grasp_force': 400.0}, 'grasp force 400.0 N; valid')):
        r = _call(graph, **fields)
        assert not r.accepted, fields
        assert words in r.message, (fields, r.message)
    graph.spin_until(lambda: False, timeout_s=1.0)
    after = np.array(joints[-1].position)
    assert np.max(np.abs(after - before)) < 0.01
