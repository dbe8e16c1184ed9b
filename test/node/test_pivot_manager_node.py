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


def test_cancel_mid_sequence_puts_the_box_down_and_ends_balanced(pivot_graph):
    """The /pivot action, canceled through the action protocol during the first incline:
    feedback follows the phases; that sequence ends with the box flat, the hands release
    it, the goal ends CANCELED; the box stands (sim pose), the robot balanced, and the
    result's measured displacement is the box's own (sim pose, start to end)."""
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped
    from hrp2_interfaces.action import Pivot
    from hrp2_interfaces.msg import TaskStatus, WbcState
    from rclpy.action import ActionClient

    from hrp2_description.quaternion import quat_xyzw_to_matrix, quat_xyzw_yaw
    graph, joints = pivot_graph
    seen = {'status': [], 'box': [], 'wbc': [], 'feedback': []}
    graph.node.create_subscription(TaskStatus, '/task/status', seen['status'].append, QOS)
    graph.node.create_subscription(PoseStamped, '/scene/object', seen['box'].append, QOS)
    graph.node.create_subscription(WbcState, '/wbc/state', seen['wbc'].append, QOS)
    _call(graph, dry_run=True)                       # the manager has its first state
    client = ActionClient(graph.node, Pivot, '/pivot')
    assert client.wait_for_server(timeout_sec=30)
    sent = client.send_goal_async(Pivot.Goal(sequences=2), feedback_callback=lambda f:
                                  seen['feedback'].append(f.feedback))
    assert graph.wait_future(sent, 60) and sent.result().accepted
    handle = sent.result()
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
    graph.spin_until(lambda: False, timeout_s=1.0)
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
