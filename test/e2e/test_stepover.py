"""End to end: scripts/stepover.py runs the whole graph (separate processes, Fast DDS, MuJoCo)
and its report.json is checked against physical tolerances.

Sizes: the paper's 50 x 150 mm box (run once per session, see conftest) and three near the
edge of the envelope the database promises (h_max(w) - 10 mm or closer): shallow-high
(20 x 160 mm, h_max 181 mm), the paper's other depth (110 x 110 mm, h_max 127 mm) and a
deep one (130 x 90 mm, h_max 117 mm: the planner refused everything from 140 mm depth on
before the database modelled the executed motion); and an infeasible one, refused with the
robot left where it was.
"""

import pytest

from task_runs import PAPER_BOX, run_stepover

SIZES = [(0.02, 0.16), (0.11, 0.11), (0.13, 0.09)]   # besides the paper's (conftest)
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
    assert (out / 'bag' / 'bag_0.mcap').stat().st_size > 1_000_000
    for name in ('fig6_foot_paths.png', 'fig7_components.png', 'com_support.png'):
        assert (out / name).stat().st_size > 10_000


def test_steps_over_the_papers_box(paper_stepover_run):
    _assert_stepped_over(*paper_stepover_run, PAPER_BOX[0])


@pytest.mark.parametrize('depth, height', SIZES)
def test_steps_over(tmp_path, depth, height):
    _assert_stepped_over(*run_stepover(tmp_path / 'run', depth, height), depth)


def test_infeasible_is_refused_and_nothing_moves(tmp_path):
    proc, r, _ = run_stepover(tmp_path / 'run', 0.05, 0.60)
    assert proc.returncode == 1
    assert not r['success'] and not r['feasible'] and not r['planned']
    assert 'infeasible' in r['reason'] and 'h_max' in r['reason']
    assert r['base_displacement_m'] < 0.002, r['base_displacement_m']
