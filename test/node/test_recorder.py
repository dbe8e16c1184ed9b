"""The recorder loses nothing and leaves a readable rosbag2 MCAP, also after SIGTERM."""

import re
import signal
import sys
import time

import pytest
from hrp2_bringup.graph import NodeSpec
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from conftest import HELPERS

TOPICS = ('/test/joints', '/test/status', '/test/plan')


def _recorder(bag_dir):
    return NodeSpec('hrp2_bringup', 'recorder', parameters={'output_dir': str(bag_dir)},
                    use_sim_time=False)


def _publisher(rate, duration):
    return NodeSpec('test', 'rate_publisher', command=(
        sys.executable, str(HELPERS / 'rate_publisher.py'), str(rate), str(duration)))


def _sequence(topic, msg):
    if topic == '/test/joints':
        return int(msg.position[0])
    if topic == '/test/status':
        return int(msg.task_id)
    return int(msg.dt)


def _read_mcap_ros2(path):
    seqs = {t: [] for t in TOPICS}
    for m in read_ros2_messages(str(path), topics=list(TOPICS)):
        seqs[m.channel.topic].append(_sequence(m.channel.topic, m.ros_msg))
    return seqs


def _read_rosbags(bag_dir):
    seqs = {t: [] for t in TOPICS}
    with AnyReader([bag_dir]) as reader:
        conns = [c for c in reader.connections if c.topic in TOPICS]
        for conn, _, raw in reader.messages(connections=conns):
            seqs[conn.topic].append(_sequence(conn.topic, reader.deserialize(raw, conn.msgtype)))
    return seqs


def _wait_exit(proc, timeout):
    deadline = time.monotonic() + timeout
    while proc.alive and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not proc.alive


@pytest.mark.wall_clock
def test_records_every_message_at_200_hz(graph, tmp_path):
    bag = tmp_path / 'bag'
    recorder = graph.start(_recorder(bag))
    publisher = graph.start(_publisher(200.0, 5.0), wait=False)
    _wait_exit(publisher, 60)
    assert 'published 1000' in publisher.stderr_tail()
    assert graph.stop_process(recorder) == 0
    expected = list(range(1000))
    via_mcap = _read_mcap_ros2(bag / 'bag_0.mcap')
    via_rosbags = _read_rosbags(bag)
    for topic in TOPICS:
        assert via_mcap[topic] == expected, topic
        assert via_rosbags[topic] == expected, topic
    # the full plan message survives field by field
    plans = [m.ros_msg for m in read_ros2_messages(str(bag / 'bag_0.mcap'), topics=['/test/plan'])]
    assert [tuple(p.com[:3]) for p in plans[:3]] == [
        (0.0, 1.0, 2.0), (1.0, 1.0, 2.0), (2.0, 1.0, 2.0)]
    # rosbag2 conventions: profile, encodings, metadata record, statistics
    with open(bag / 'bag_0.mcap', 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert summary.statistics.message_count >= 3000
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    assert all('offered_qos_profiles' in c.metadata for c in summary.channels.values())
    plan_schema = next(s for s in summary.schemas.values()
                       if s.name == 'hrp2_interfaces/msg/WholeBodyPlan')
    assert b'MSG: std_msgs/Header' in plan_schema.data
    assert b'MSG: builtin_interfaces/Time' in plan_schema.data   # a dependency's dependency
    assert 'serialized_metadata' in metadata['rosbag2']
    assert metadata['rosbag2']['ros_distro'] == 'jazzy'
    # the recorder printed its per-topic counts
    assert re.search(r'/test/plan\s+1000', recorder.stderr_tail(20))


def test_sigterm_mid_run_leaves_a_readable_file(graph, tmp_path):
    """SIGTERM while a publisher goes on: the recorder drains for at most 2 s and closes
    the bag while the publisher is still publishing (it kept the bag open as long as
    messages came); every message it took is in the file, in order."""
    bag = tmp_path / 'bag'
    recorder = graph.start(_recorder(bag))
    publisher = graph.start(_publisher(200.0, 12.0), wait=False)
    # mid-run: the publisher has started, and this process (subscribed only after it started,
    # so that it cannot be the subscriber the publisher waited for) has seen 1 s of messages
    assert graph.spin_until(lambda: 'publishing' in publisher.stderr_tail(5), timeout_s=60)
    seen = []
    graph.node.create_subscription(JointState, '/test/joints', seen.append, 100)
    assert graph.spin_until(lambda: len(seen) >= 200, timeout_s=60)
    assert 'published' not in publisher.stderr_tail(5)     # still publishing
    recorder.popen.send_signal(signal.SIGTERM)
    recorder.popen.wait(timeout=20)
    assert recorder.popen.returncode == 0
    assert publisher.alive and 'published' not in publisher.stderr_tail(5)
    counts = dict(re.findall(r'(/test/\w+)\s+(\d+)', recorder.stderr_tail(20)))
    seqs = _read_mcap_ros2(bag / 'bag_0.mcap')
    for topic in TOPICS:
        got = seqs[topic]
        assert len(got) > 50, topic
        assert got == list(range(len(got))), f'{topic}: gap or reorder'
        assert len(got) == int(counts[topic]), topic
    assert _read_rosbags(bag) == seqs
    graph.stop_process(publisher)


def test_a_latched_topic_subscribed_before_its_publisher_is_recorded_once(graph, tmp_path):
    """A topic that first has only a subscriber (a task node waiting for /scene/obstacle) is
    subscribed early, volatile; when its publisher, a new process that publishes at start
    before it has discovered the recorder (as the sim does), turns out latched, the
    recorder subscribes again and gets that message, once."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    bag = tmp_path / 'bag'
    graph.node.create_subscription(String, '/test/latched', lambda _: None, latched)
    recorder = graph.start(_recorder(bag))
    graph.spin_until(lambda: False, timeout_s=1.0)         # it has seen the subscriber only
    publisher = graph.start(NodeSpec('test', 'latched_publisher', command=(
        sys.executable, '-c', LATCHED_PUBLISHER)), wait=False)
    assert graph.spin_until(lambda: 'published' in publisher.stderr_tail(5), timeout_s=30)

    def subscribed_latched():     # the recorder's subscription, as the graph shows it
        return any(i.node_name == 'recorder'
                   and i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                   for i in graph.node.get_subscriptions_info_by_topic('/test/latched'))
    graph.spin_until(subscribed_latched, timeout_s=5.0)   # not if the first one got it
    graph.spin_until(lambda: False, timeout_s=1.0)
    graph.stop_process(recorder)
    graph.stop_process(publisher)
    got = [m.ros_msg.data for m in read_ros2_messages(str(bag / 'bag_0.mcap'),
                                                        topics=['/test/latched'])]
    assert got == ['scene']


LATCHED_PUBLISHER = """
import sys, time, rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('latched_publisher')
pub = node.create_publisher(String, '/test/latched', QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
pub.publish(String(data='scene'))
print('published', file=sys.stderr, flush=True)
end = time.monotonic() + 30
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
"""
