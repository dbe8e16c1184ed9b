"""End to end: scripts/stepover.py runs the whole graph (separate processes, Fast DDS, MuJoCo)
and its report.json is checked against physical tolerances.

Sizes: the paper's 50 x 150 mm box (run once per session, see conftest) and three at the
edge of what the planner plans, each within the database's h_max(w) - 10 mm (the upper body
leaning to move the CoM): shallow-high (20 x 210 mm, h_max 220.5 mm), the paper's depth
at the 200 mm the issue asks for (50 x 200 mm, h_max 216.9 mm; 150 mm before the lean) and
the paper's other depth (110 x 160 mm, h_max 172.3 mm; 110 mm before); and an infeasible
one, refused with the robot left where it was; and a run stopped with Ctrl-C.
"""

import os
import signal
import subprocess
import sys

import pytest

from task_runs import EDGE_BOXES, INFEASIBLE_BOX, PAPER_BOX, STEPOVER, stepover_key

# Executed clearance may fall short of the planned one by the tracking of the feet: measured
# here, the swing sole follows its plan within 2.6 mm while it crosses the box (/wbc/state
# sole task errors) and a landed sole stands up to 3.9 mm closer to the box than planned
# (120 x 50 mm). The plan's margin minus this is what the execution must keep.
TRACKING_TOLERANCE_M = 0.004


def _assert_stepped_over(proc, r, out, depth):
    assert r['success'], r['reason']
    assert proc.returncode == 0
    assert r['feasible'] and r['planned']                # database, then the planner
    assert r['collisions'] == 0                          # no robot-obstacle contact
    assert r['leg_contacts'] == 0                        # no leg on the other one
    assert not r['fell']
    # measured in MuJoCo from the bag at every recorded state, against the planned margin
    assert r['min_clearance_m'] >= r['planned_min_clearance_m'] - TRACKING_TOLERANCE_M, (
        r['min_clearance_m'], r['planned_min_clearance_m'])
    # the CoM (recomputed from the recorded state) inside the hull of the sole-floor
    # contacts the sim measured, by 10 mm; the controller's own view keeps 20 mm
    assert r['min_com_margin_m'] > 0.01
    assert r['min_com_margin_controller_m'] > 0.02
    assert r['max_com_outside_support_m'] == 0.0
    far = r['request']['near_face_x'] + depth
    assert all(x > far for x in r['final_heel_x_m'].values())  # both feet beyond the box
    assert r['lockstep_misses'] == 0
    assert r['recorder_exit_code'] == 0    # the bag closed by the recorder itself
    assert (out / 'bag' / 'bag_0.mcap').stat().st_size > 1_000_000
    for name in ('fig6_foot_paths.png', 'fig7_components.png', 'com_support.png'):
        assert (out / name).stat().st_size > 10_000


def test_steps_over_the_papers_box(paper_stepover_run):
    _assert_stepped_over(*paper_stepover_run, PAPER_BOX[0])


@pytest.mark.parametrize('depth, height', EDGE_BOXES)
def test_steps_over(task_runs, depth, height):
    _assert_stepped_over(*task_runs[stepover_key(depth, height)], depth)


def test_infeasible_is_refused_and_nothing_moves(task_runs):
    proc, r, _ = task_runs[stepover_key(*INFEASIBLE_BOX)]
    assert proc.returncode == 1
    assert not r['success'] and not r['feasible'] and not r['planned']
    assert 'infeasible' in r['reason'] and 'h_max' in r['reason']
    assert r['base_displacement_m'] < 0.002, r['base_displacement_m']


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc: each process's parent)."""
    parents = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                stat = open(f'/proc/{entry}/stat').read()
            except OSError:
                continue
            parents[int(entry)] = int(stat.rsplit(')', 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        stat = open(f'/proc/{pid}/stat').read()
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


def test_sigint_mid_run_stops_every_process_and_closes_the_bag(tmp_path):
    """Ctrl-C to scripts/stepover.py while the robot steps: the script stops every node it
    started (none left running), the recorder closes its bag (complete, readable), and the
    script exits 130 with a plain message, no traceback."""
    from hrp2_bringup.bag_replay import bag_info
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, str(STEPOVER), '--depth', '0.05', '--height',
                             '0.15', '--out', str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if line.startswith('stepover: accepted'):
                break
        nodes = _descendants(proc.pid)
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    output = ''.join(lines) + rest
    print(output)
    assert any(line.startswith('stepover: accepted') for line in lines), output
    assert len(nodes) >= 5, nodes                 # sim, feasibility, controller, planner, bag
    assert proc.returncode == 130, output
    assert 'interrupted; every node of the graph was stopped' in rest
    assert 'Traceback' not in output
    assert not [p for p in nodes if _alive(p)]
    info = bag_info(out / 'bag' / 'bag_0.mcap')
    assert info.complete, info.problem
    assert info.topic('/joint_states').count > 0
