"""The sim_bridge node in its own process, in lockstep with a command source."""

import numpy as np
import pytest
from command_source import CommandSource
from geometry_msgs.msg import PoseStamped, WrenchStamped
from hrp2_bringup.graph import NodeSpec
from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.robot_model import half_sitting_joint_positions
from hrp2_interfaces.msg import Obstacle
from hrp2_interfaces.srv import ResetSim
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String

HOME = half_sitting_joint_positions()
WEIGHT = 58.0 * 9.81


def bridge(scenario='stand', **params):
    return NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': scenario, **params},
                    wait_for_topics=('/joint_states',), wait_for_services=('/sim/reset',))


def test_stands_ten_seconds_in_lockstep(graph):
    # the command source is this process, which also takes every state topic message by
    # message: on a loaded clean clone it once answered a tick 0.5 s late (one miss); a
    # sim that does not wait, or waits for the wrong stamp, still misses every tick
    graph.start(bridge(lockstep_timeout_s=2.0))
    forces = {}
    for name in ('l_ankle', 'r_ankle'):
        graph.node.create_subscription(WrenchStamped, f'/ft/{name}',
                                       lambda m, n=name: forces.__setitem__(n, m), 10)
    source = CommandSource(graph.node, lambda t, s: HOME)
    assert graph.spin_until(lambda: source.time >= 10.0, timeout_s=120)
    graph.spin_until(lambda: source.status is not None and source.status.steps >= 10000, 5)
    first, last = source.odom[0].pose.pose.position, source.odom[-1].pose.pose.position
    drift = np.linalg.norm([last.x - first.x, last.y - first.y, last.z - first.z])
    assert drift < 0.005, f'base drift {drift * 1000:.2f} mm'
    assert source.status.running and source.status.lockstep_misses == 0
    fz = forces['l_ankle'].wrench.force.z + forces['r_ankle'].wrench.force.z
    assert fz == pytest.approx(WEIGHT, rel=0.02)
    assert not [c for msg in source.contacts for c in msg.contacts if c.kind == 'robot_floor']
    # every tick was published once and in order
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in source.states]
    assert np.allclose(np.diff(stamps)[np.diff(stamps) > 0], 0.005)


def test_the_first_step_waits_for_the_recorder_and_its_bag_starts_at_zero(graph, tmp_path):
    from hrp2_tasks.run_statistics import read_topics
    from hrp2_tasks.stamps import header_seconds
    graph.start(bridge(recorder_node='recorder'))
    source = CommandSource(graph.node, lambda t, s: HOME)
    # answered, but no recorder: the world does not step
    graph.spin_until(lambda: False, timeout_s=2.0)
    assert source.states and source.time == 0.0
    assert source.status is not None and source.status.steps == 0
    recorder = graph.start(NodeSpec('hrp2_bringup', 'recorder', use_sim_time=False,
                                    parameters={'output_dir': str(tmp_path / 'bag')}))
    assert graph.spin_until(lambda: source.time >= 1.0, timeout_s=60)
    graph.stop_process(recorder)
    bag = read_topics(tmp_path / 'bag' / 'bag_0.mcap', ('/joint_states', '/odom', '/ft/l_wrist',
                                                         '/sim/contacts', '/sim/robot_state'))
    for topic, messages in bag.items():
        # no contact yet at t = 0 (the robot is placed, not settled): none published
        first = 0.005 if topic == '/sim/contacts' else 0.0
        assert messages and header_seconds(messages[0]) == first, topic
        stamps = sorted({header_seconds(m) for m in messages})
        assert np.allclose(np.diff(stamps), 0.005), topic     # no tick lost after t = 0


def _run_sequence(graph, commands, seconds):
    def policy(t, _):
        return commands[min(int(round(t / 0.005)), len(commands) - 1)]
    source = CommandSource(graph.node, policy)
    assert graph.spin_until(lambda: source.time >= seconds, timeout_s=60)
    # keep only the first state of each stamp (the bridge repeats t=0 until a command came)
    seen, rows = set(), []
    for s in source.states:
        key = (s.header.stamp.sec, s.header.stamp.nanosec)
        if key not in seen and s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 <= seconds:
            seen.add(key)
            rows.append(list(s.position) + list(s.velocity))
    return np.array(rows)


def test_two_runs_with_the_same_commands_are_bit_identical(tmp_path):
    from hrp2_bringup.graph import Graph
    rng = np.random.default_rng(11)
    commands = HOME + 0.02 * rng.standard_normal((400, 30))
    runs = []
    for i in range(2):
        g = Graph(tmp_path / f'run{i}', use_sim_time=False)
        try:
            g.start(bridge('pivot'))
            runs.append(_run_sequence(g, commands, 1.5))
        finally:
            g.stop()
    assert runs[0].shape == runs[1].shape and len(runs[0]) == 301
    assert np.array_equal(runs[0], runs[1])


def test_bad_commands_are_rejected_and_the_robot_holds(graph):
    # 0.4 s: the command source in this process must answer every other tick in time even
    # on a loaded machine (at 0.1 s one slow answer counted a 13th miss in CI)
    graph.start(bridge(lockstep_timeout_s=0.4))
    bad = {
        1.0: JointState(name=list(JOINT_NAMES), position=[float('nan')] * 30),
        1.1: JointState(name=list(JOINT_NAMES), position=[0.0] * 29),
        1.2: JointState(name=['wing'] + list(JOINT_NAMES[1:]), position=[0.0] * 30),
    }
    head = JOINT_NAMES.index('head_yaw')
    turned = HOME.copy()
    turned[head] = 99.0  # far out of its +-45 deg: clamped, counted

    def policy(t, _):
        for when, msg in bad.items():
            if abs(t - when) < 1e-6:
                return msg
        if abs(t - 1.3) < 1e-6:
            return turned
        if 1.3 < t < 1.35:
            return None  # silence: the bridge must hold the last command and count misses
        return HOME if t < 1.3 else HOME
    source = CommandSource(graph.node, policy)
    assert graph.spin_until(lambda: source.time >= 2.5, timeout_s=60)
    graph.spin_until(lambda: source.status is not None
                     and source.status.header.stamp.sec >= 2, 5)
    status = source.status
    assert status.rejected_commands == 3
    assert status.clamped_commands == 1
    assert status.running
    # ticks 1.305 .. 1.345 s got no command (9), and a rejected command is no answer (3)
    assert status.lockstep_misses == 9 + 3
    positions = source.positions()
    times = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in source.states])
    # during the silence the clamped head target (45 deg) was held
    held = positions[(times > 1.33) & (times < 1.36)][:, head]
    assert np.all(held > np.radians(5)), held
    # the rejected commands changed nothing: the robot stood still through them
    window = positions[(times > 0.9) & (times < 1.29)]
    assert np.max(np.abs(window - HOME)) < 0.05
    base = source.odom[-1].pose.pose.position
    assert base.z > 0.55


def test_reset_scenarios_and_refuse_unknown_ones(graph):
    graph.start(bridge())
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    seen = {}
    graph.node.create_subscription(Obstacle, '/scene/obstacle',
                                   lambda m: seen.__setitem__('obstacle', m), latched)
    graph.node.create_subscription(String, '/robot_description',
                                   lambda m: seen.__setitem__('urdf', m), latched)
    graph.node.create_subscription(PoseStamped, '/scene/object',
                                   lambda m: seen.__setitem__('object', m), 10)
    resp = graph.call(ResetSim, '/sim/reset', ResetSim.Request(scenario='fly'))
    assert not resp.success and 'stand, stepover, pivot' in resp.message
    request = ResetSim.Request(scenario='stepover')
    request.obstacle.depth, request.obstacle.height, request.obstacle.width = 0.1, 0.05, 0.5
    request.obstacle.pose.position.x = 0.5
    assert graph.call(ResetSim, '/sim/reset', request).success
    assert graph.spin_until(lambda: 'obstacle' in seen and seen['obstacle'].depth == 0.1
                            and 'urdf' in seen, 10)
    assert seen['obstacle'].pose.position.x == pytest.approx(0.5)
    assert '<robot name="hrp2">' in seen['urdf'].data
    bad = ResetSim.Request(scenario='stepover')
    bad.obstacle.depth, bad.obstacle.height = -0.1, 0.1
    resp = graph.call(ResetSim, '/sim/reset', bad)
    assert not resp.success and 'depth' in resp.message
    assert graph.call(ResetSim, '/sim/reset', ResetSim.Request(scenario='pivot')).success
    assert graph.spin_until(lambda: 'object' in seen, 10)
    assert seen['object'].pose.position.z == pytest.approx(0.6, abs=0.01)
