"""The orchestrator: start a graph, report failures with the node's output, leave nothing."""

import os
import signal
import subprocess
import sys
import time

import pytest
from hrp2_bringup.graph import ExecutableNotFound, Graph, NodeSpec, NodeStartError
from std_msgs.msg import String

from conftest import HELPERS

THREE_NODES = [
    NodeSpec('feasibility_service', 'feasibility_server',
             wait_for_services=('/feasibility/check',)),
    NodeSpec('stepover_planner', 'stepover_planner', wait_for_services=('/stepover/request',)),
    NodeSpec('pivot_manager', 'pivot_manager', wait_for_services=('/pivot/request',)),
]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead for our purpose
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split()[2] != 'Z'
    except FileNotFoundError:
        return False


def test_three_node_graph_starts_and_stops_cleanly(tmp_path):
    graph = Graph(tmp_path, use_sim_time=False)
    procs = graph.start_all(THREE_NODES)
    services = {n for n, _ in graph.node.get_service_names_and_types()}
    assert {'/feasibility/check', '/stepover/request', '/pivot/request'} <= services
    pids = [p.popen.pid for p in procs]
    graph.stop()
    assert not any(_alive(pid) for pid in pids)
    assert all(p.popen.returncode is not None for p in procs)


def test_failing_node_is_reported_with_its_output(graph, tmp_path):
    # the recorder refuses a non-empty output directory: it must exit and we must say why
    busy = tmp_path / 'busy'
    busy.mkdir()
    (busy / 'something').write_text('x')
    spec = NodeSpec('hrp2_bringup', 'recorder', parameters={'output_dir': str(busy)},
                    wait_for_topics=('/never',), ready_timeout_s=30)
    with pytest.raises(NodeStartError) as err:
        graph.start(spec)
    text = str(err.value)
    assert "node 'recorder'" in text and 'exited with code' in text
    assert 'is not empty' in text  # the node's own traceback is shown


def test_unknown_executable_lists_the_available_ones(graph):
    with pytest.raises(ExecutableNotFound) as err:
        graph.start(NodeSpec('hrp2_bringup', 'no_such_node'))
    assert "'recorder'" in str(err.value)


def test_an_unknown_executable_among_several_starts_none_of_them(graph):
    with pytest.raises(ExecutableNotFound):
        graph.start_all([THREE_NODES[0], NodeSpec('hrp2_bringup', 'no_such_node')])
    assert graph.processes == []


def test_node_that_never_gets_ready_times_out(graph):
    spec = NodeSpec('feasibility_service', 'feasibility_server',
                    wait_for_services=('/not/offered',), ready_timeout_s=3)
    with pytest.raises(NodeStartError, match=r'still missing: \[\'/not/offered\'\]'):
        graph.start(spec)


def test_no_orphans_when_the_orchestrator_is_killed(tmp_path):
    """Nodes started from a thread that has ended live on (the death signal is tied to the
    process, not that thread) and die when the orchestrator is SIGKILLed."""
    pid_file = tmp_path / 'pids'
    script = HELPERS / 'orchestrate_and_hang.py'
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path / 'logs'), str(pid_file)])
    deadline = time.monotonic() + 60
    while not pid_file.exists() and time.monotonic() < deadline:
        assert proc.poll() is None, 'orchestrator script died early'
        time.sleep(0.1)
    pids = [int(p) for p in pid_file.read_text().split()]
    assert len(pids) == 3 and all(_alive(p) for p in pids)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 15
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids), 'node processes outlived their orchestrator'


def test_two_graphs_on_one_machine_do_not_cross_talk(tmp_path):
    a = Graph(tmp_path / 'a', use_sim_time=False)
    b = Graph(tmp_path / 'b', use_sim_time=False)
    try:
        assert a.domain_id != b.domain_id
        a.start(THREE_NODES[0])
        b.start(THREE_NODES[1])
        got_a, got_b = [], []
        a.node.create_subscription(String, '/chatter', got_a.append, 10)
        b.node.create_subscription(String, '/chatter', got_b.append, 10)
        pub_a = a.node.create_publisher(String, '/chatter', 10)
        assert a.spin_until(lambda: pub_a.publish(String(data='a')) or bool(got_a), 10, 0.05)
        b.spin_until(lambda: False, 2.0)
        a_services = {n for n, _ in a.node.get_service_names_and_types()}
        b_services = {n for n, _ in b.node.get_service_names_and_types()}
        assert '/feasibility/check' in a_services and '/stepover/request' not in a_services
        assert '/stepover/request' in b_services
        # B's stepover_planner has a client of /feasibility/check, so the name is listed in B;
        # what must not be there is a server
        from hrp2_interfaces.srv import CheckFeasibility
        assert not b.node.create_client(CheckFeasibility, '/feasibility/check').service_is_ready()
        assert got_b == []
    finally:
        a.stop()
        b.stop()


def test_a_graph_leaves_this_process_environment_as_it_was(tmp_path, monkeypatch):
    """The graph's discovery range and domain go to its children and its own rclpy context,
    not into os.environ of the process that made it."""
    monkeypatch.delenv('ROS_AUTOMATIC_DISCOVERY_RANGE', raising=False)
    before = dict(os.environ)
    graph = Graph(tmp_path, use_sim_time=False)
    try:
        assert graph.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        assert graph.env['ROS_DOMAIN_ID'] == str(graph.domain_id)
        assert dict(os.environ) == before
    finally:
        graph.stop()


def test_collected_topics_come_whole_and_in_order_also_after_a_pause(graph):
    """GraphClient.collect: three topics at 400 Hz from another process, into a list and
    through a callable; for one second in the middle nothing spins (they wait in the
    subscriptions' history). Every message arrives, each once, in the order sent."""
    from hrp2_interfaces.msg import TaskStatus, WholeBodyPlan
    from sensor_msgs.msg import JointState
    joints, statuses, plans = [], [], []
    graph.collect(JointState, '/test/joints', joints)
    graph.collect(TaskStatus, '/test/status', lambda m: statuses.append(int(m.task_id)))
    graph.collect(WholeBodyPlan, '/test/plan', plans)
    publisher = graph.start(NodeSpec('test', 'rate_publisher', command=(
        sys.executable, str(HELPERS / 'rate_publisher.py'), '400', '2')), wait=False)
    assert graph.spin_until(lambda: len(joints) >= 100, timeout_s=60), publisher.stderr_tail()
    assert len(joints) < 700                          # the pause below falls mid-stream
    time.sleep(1.0)
    assert graph.spin_until(lambda: len(plans) >= 800 and len(statuses) >= 800, timeout_s=30)
    graph.spin_until(lambda: False, timeout_s=0.5)    # nothing more comes
    assert [int(m.position[0]) for m in joints] == list(range(800))
    assert statuses == list(range(800))
    assert [int(m.dt) for m in plans] == list(range(800))
