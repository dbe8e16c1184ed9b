"""scripts/replay.py on the paper's step-over run (recorded once per session by the real
graph): --info, --check (and a tampered report it must reject), --plot (the same figures
as the task script), --resim (bit-identical, and a changed command it must notice), a bag
cut short, and republishing into a running rmc_controller with use_sim_time. The --check,
--plot and --resim of the run's own bag run in the background right after the run
(task_runs' follow-ups); the tests read their output.
"""

import json
import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from conftest import REPO_ROOT

SCRIPT = REPO_ROOT / 'scripts' / 'replay.py'


def _replay(*args, env=None, timeout=300):
    proc = subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env)
    print(proc.stdout[-3000:], proc.stderr[-3000:])
    assert 'Traceback' not in proc.stdout + proc.stderr
    return proc


def _copy_run(run, dst):
    """A copy of the run's report and bag that a test may change."""
    dst.mkdir()
    shutil.copytree(run / 'bag', dst / 'bag')
    shutil.copy(run / 'report.json', dst / 'report.json')
    return dst


def test_info_lists_what_the_recorder_wrote(paper_stepover_run):
    _, _, run = paper_stepover_run
    proc = _replay(run, '--info')
    assert proc.returncode == 0
    meta = yaml.safe_load((run / 'bag' / 'metadata.yaml').read_text())
    meta = meta['rosbag2_bagfile_information']
    assert f'Messages:          {meta["message_count"]}' in proc.stdout
    lines = {line.split()[0]: line for line in proc.stdout.splitlines()
             if line.startswith('  /')}
    for topic in meta['topics_with_message_count']:
        name = topic['topic_metadata']['name']
        assert f' {topic["message_count"]} msgs' in lines[name], lines[name]
    assert 'transient_local' in lines['/robot_description']
    assert 'volatile' in lines['/joint_states']


def _follow_up(task_runs, mode: str):
    """scripts/replay.py ``--mode`` on the paper step-over's run, run in the background
    right after it (task_runs)."""
    from task_runs import PAPER_BOX, stepover_key
    return task_runs.follow_up(stepover_key(*PAPER_BOX), mode)


def test_check_agrees_with_the_report_and_rejects_a_tampered_one(paper_stepover_run,
                                                                 task_runs, tmp_path):
    _, report, run = paper_stepover_run
    proc = _follow_up(task_runs, 'check')
    assert proc.returncode == 0, proc.stdout
    assert 'DIFFERS' not in proc.stdout
    assert 'min_com_margin_m' in proc.stdout and 'min_clearance_m' in proc.stdout
    tampered = _copy_run(run, tmp_path / 'tampered')
    changed = dict(report, min_clearance_m=report['min_clearance_m'] + 0.001, collisions=1)
    (tampered / 'report.json').write_text(json.dumps(changed))
    proc = _replay(tampered, '--check')
    assert proc.returncode == 1
    differs = [line.split()[0] for line in proc.stdout.splitlines() if 'DIFFERS' in line]
    assert differs == ['collisions', 'min_clearance_m'], differs


def test_a_bag_cut_short_is_reported_plainly(paper_stepover_run, tmp_path):
    _, _, run = paper_stepover_run
    cut = _copy_run(run, tmp_path / 'cut')
    mcap = cut / 'bag' / 'bag_0.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * 0.6)])
    proc = _replay(cut, '--info')
    assert proc.returncode == 1
    assert 'Incomplete:' in proc.stdout and 'cut short' in proc.stdout
    proc = _replay(cut, '--check')
    assert proc.returncode == 1
    assert 'incomplete' in proc.stderr and 'need the whole run' in proc.stderr


def test_a_start_past_the_end_of_the_bag_is_refused(paper_stepover_run):
    """Nothing to republish: said with the bag's length, exit 2, before any publisher."""
    _, _, run = paper_stepover_run
    proc = _replay(run, '--start', '100000')
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'past the end of the bag' in proc.stderr and 's long)' in proc.stderr
    assert 'topics' not in proc.stdout      # no "replay: N topics, ..." line: nothing set up


def test_a_cut_anywhere_is_read_as_far_as_it_goes(paper_stepover_run, tmp_path):
    """Wherever the cut falls (a chunk, a message index, a record header: each makes the
    mcap reader raise something else; CI once cut into an index), the info and the raw
    messages stop at the break and say so."""
    from hrp2_bringup.bag_replay import ReplayError, bag_info, raw_messages
    _, _, run = paper_stepover_run
    data = (run / 'bag' / 'bag_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    seen = set()
    for end in range(40_000, min(len(data), 1_200_000), 7_919):
        cut.write_bytes(data[:end])
        try:
            info = bag_info(cut)
        except ReplayError as exc:   # the cut falls in the first chunk
            assert 'holds no readable MCAP messages' in str(exc)
            continue
        assert not info.complete and 'cut short' in info.problem
        seen.update(re.findall(r'breaks off after \d+ messages \((\w+)\)', info.problem))
        assert sum(1 for _ in raw_messages(cut)) == info.message_count > 0
    print(sorted(seen))


def test_plot_redraws_the_task_scripts_figures(paper_stepover_run, task_runs):
    import matplotlib.image as mpimg
    from task_runs import REPLOT_DIR
    _, report, run = paper_stepover_run
    proc = _follow_up(task_runs, 'plot')
    assert proc.returncode == 0
    for path in report['figures']:
        name = os.path.basename(path)
        again = mpimg.imread(run / REPLOT_DIR / name)
        assert np.array_equal(mpimg.imread(run / name), again), name


def test_resim_is_bit_identical_and_notices_a_changed_command(paper_stepover_run, task_runs):
    from hrp2_sim_bridge.resimulate import resimulate
    from hrp2_tasks.run_statistics import read_topics
    from hrp2_tasks.stamps import header_seconds
    from replay import RESIM_TOPICS
    _, _, run = paper_stepover_run
    proc = _follow_up(task_runs, 'resim')
    assert proc.returncode == 0
    assert 'bit-identical' in proc.stdout
    bag = read_topics(run / 'bag' / 'bag_0.mcap', RESIM_TOPICS)
    # the sim's first step waited for the recorder: its bag holds the run from t = 0 (one
    # whose recorder matched /joint_states late began at 2.845 s)
    assert min(header_seconds(m) for m in bag['/joint_states']) == 0.0
    assert min(header_seconds(m) for m in bag['/odom']) == 0.0
    k = len(bag['/joint_commands']) // 2
    position = list(bag['/joint_commands'][k].position)
    position[0] += 0.01                           # one joint, one tick, 0.01 rad
    bag['/joint_commands'][k].position = position
    tail = bag['/joint_commands'][-3:]            # lost as the graph stopped: an end, not a gap
    del bag['/joint_commands'][-3:]
    result = resimulate(bag)
    assert result.missing_commands == []
    last_command = max(header_seconds(m) for m in bag['/joint_commands'])
    # every state after the one the last command answers (its result is one of them): those
    # the removed commands answered, and the last state if the graph stopped before its
    # command (the sim stops first; its last state's command is in the bag or not)
    assert result.tail_states == sum(header_seconds(m) > last_command + 1e-6
                                     for m in bag['/joint_states'])
    last_state = max(header_seconds(m) for m in bag['/joint_states'])
    unanswered = header_seconds(tail[-1]) < last_state - 1e-6
    # a removed command answers a recorded state, unless the sim was stopped after its
    # /sim/robot_state (which the controller answered) and before that tick's /joint_states
    answered = sum(header_seconds(m) <= last_state + 1e-6 for m in tail)
    assert result.tail_states == answered + unanswered
    assert not result.identical
    assert result.max_deviation['joint_positions_rad'] > 1e-4
    assert result.first_difference_s > header_seconds(bag['/joint_commands'][k])


def test_resim_of_a_bag_that_lost_its_first_states_compares_from_the_first_one_it_has(
        paper_stepover_run):
    """A recorder that subscribed late lost the first states, not the commands: the
    re-simulation starts at t = 0 all the same and compares from the first recorded state;
    a bag with no state to compare is not called identical."""
    from hrp2_sim_bridge.resimulate import resimulate
    from hrp2_tasks.run_statistics import read_topics
    from hrp2_tasks.stamps import header_seconds
    from replay import RESIM_TOPICS
    _, _, run = paper_stepover_run
    bag = read_topics(run / 'bag' / 'bag_0.mcap', RESIM_TOPICS)
    for topic in ('/joint_states', '/odom', '/scene/object'):
        bag[topic] = [m for m in bag.get(topic, []) if header_seconds(m) >= 1.0]
    result = resimulate(bag)
    assert result.identical
    assert result.first_state_s == pytest.approx(1.0, abs=1e-9)
    last_command = max(header_seconds(m) for m in bag['/joint_commands'])
    assert result.ticks == len({header_seconds(m) for m in bag['/joint_states']
                                if header_seconds(m) <= last_command + 1e-6})
    bag['/joint_states'] = []
    empty = resimulate(bag)
    assert empty.ticks == 0 and not empty.identical


def _window_of_sim_time(bag, t0: float, t1: float) -> tuple[str, str]:
    """--start/--end (bag receive time, s) of the /joint_states stamped t0 to t1 s of sim
    time: the same simulated span whatever the recording machine's speed (4 s of receive
    time held 75 states on one slow machine, 60 at the start of the motion on another)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from hrp2_bringup.bag_replay import bag_info, raw_messages
    from hrp2_tasks.stamps import header_seconds
    start = bag_info(bag).start_ns
    times = [(header_seconds(deserialize_message(data, JointState)), log_ns)
             for _, log_ns, data in raw_messages(bag, ['/joint_states'])]
    first = min(log for stamp, log in times if stamp >= t0)
    last = min(log for stamp, log in times if stamp >= t1)
    # just before each message's receive time: no rounding puts a message on the edge
    return f'{(first - start - 1000) * 1e-9:.9f}', f'{(last - start - 1000) * 1e-9:.9f}'


def test_republished_bag_drives_a_second_controller(paper_stepover_run, graph):
    """Sensors, odometry and /clock of 4 s of the run's motion republished into a running
    rmc_controller (use_sim_time): it ticks on them, and nothing is lost. A subscriber that
    joins while the replay runs still gets the latched /robot_description."""
    from hrp2_bringup.graph import NodeSpec
    from hrp2_interfaces.msg import WbcState
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    _, _, run = paper_stepover_run
    graph.start(NodeSpec('rmc_controller', 'rmc_controller', use_sim_time=True,
                         wait_for_services=('/wbc/execute',)))
    states, joints, latched = [], [], []
    graph.collect(WbcState, '/wbc/state', states)
    graph.collect(JointState, '/joint_states', joints)
    topics = '/clock,/sim/robot_state,/joint_states,/odom,/ft/l_ankle,/ft/r_ankle,' \
             '/ft/l_wrist,/ft/r_wrist,/robot_description'
    bag = run / 'bag' / 'bag_0.mcap'
    window_start, window_end = _window_of_sim_time(bag, 10.0, 14.0)
    replay = subprocess.Popen(
        [sys.executable, str(SCRIPT), str(run), '--topics', topics, '--start', window_start,
         '--end', window_end, '--delay', '3', '--rate', '0.5'],   # half the recorded pace:
        env=graph.env, stdout=subprocess.PIPE,   # a loaded machine's controller keeps up
        stderr=subprocess.STDOUT, text=True)
    try:
        graph.spin_until(lambda: len(joints) > 50, timeout_s=60)
        graph.node.create_subscription(String, '/robot_description', latched.append, QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 120
        while replay.poll() is None and time.monotonic() < deadline:
            graph.spin_until(lambda: False, timeout_s=0.2)
        graph.spin_until(lambda: False, timeout_s=1.0)
    finally:
        if replay.poll() is None:
            replay.kill()
        output = replay.communicate()[0]
    print(output)
    assert replay.returncode == 0, output
    from hrp2_tasks.stamps import header_seconds
    stamps = [header_seconds(m) for m in joints]
    from hrp2_bringup.bag_replay import bag_info, raw_messages
    start = bag_info(bag).start_ns      # the script's own arithmetic for the window
    window = list(raw_messages(bag, ['/joint_states'], start + int(float(window_start) * 1e9),
                               start + int(float(window_end) * 1e9)))
    assert len(joints) == len(window) == 800, (len(joints), len(window))   # none lost
    assert stamps == sorted(stamps)
    assert latched and 'robot' in latched[0].data
    ticked = [header_seconds(s) for s in states]
    assert len(ticked) > 0.8 * len(window), len(ticked)   # the controller ticked on them
    # only within the replayed window; the window's end may fall between a tick's /clock
    # and its /joint_states (recorded a little later), so the last tick may be one period on
    # (one clean-clone run: last tick 0.755 s, last state 0.750 s)
    from hrp2_description.world_constants import CONTROL_PERIOD_S
    assert min(ticked) >= min(stamps) - 1e-9
    assert max(ticked) <= max(stamps) + CONTROL_PERIOD_S + 1e-9, (max(ticked), max(stamps))


def test_foxglove_layout_names_what_the_bag_holds(paper_stepover_run):
    """Every topic the layout plots or draws is recorded (the pivot's plan markers only in
    pivot runs), and the robot in the 3D panel comes from recorded link markers."""
    import re

    from hrp2_tasks.run_statistics import read_topics
    _, _, run = paper_stepover_run
    layout = json.loads((REPO_ROOT / 'docs' / 'foxglove' / 'hrp2_layout.json').read_text())
    text = json.dumps(layout['configById'])
    topics = set(re.findall(r'"(/[a-z_/]+?)(?:[."\[{])', text))
    recorded = {line.split()[0] for line in _replay(run, '--info').stdout.splitlines()
                if line.startswith('  /')}
    assert topics - recorded == {'/visualization/pivot_plan'}, topics - recorded
    markers = read_topics(run / 'bag' / 'bag_0.mcap', ['/visualization/scene'])
    names = {m.ns for m in markers['/visualization/scene'][0].markers}
    for ns in re.findall(r'ns==\\"([a-z_]+)\\"', text):
        assert ns in names, ns
    assert {'base_link_collision', 'l_foot_link_collision', 'r_hand_link_collision'} <= names
