"""End to end: scripts/stepover.py runs the whole graph (separate processes, Fast DDS, MuJoCo)
and its report.json is checked against physical tolerances.

Sizes: the paper's 50 x 150 mm box, a shallow-high (20 x 160 mm), a deep-low (120 x 50 mm)
and one near the planner's limit for its depth (80 x 130 mm); and an infeasible one, refused
with the robot left where it was.
"""

import json
import subprocess
import sys

import pytest

from conftest import REPO_ROOT

SCRIPT = REPO_ROOT / 'scripts' / 'stepover.py'
SIZES = [(0.05, 0.15), (0.02, 0.16), (0.12, 0.05), (0.08, 0.13)]


def _run(tmp_path, depth, height):
    out = tmp_path / 'run'
    proc = subprocess.run([sys.executable, str(SCRIPT), '--depth', str(depth), '--height',
                           str(height), '--out', str(out)], capture_output=True, text=True,
                          timeout=900)
    report = json.loads((out / 'report.json').read_text())
    return proc, report, out


@pytest.mark.parametrize('depth, height', SIZES)
def test_steps_over(tmp_path, depth, height):
    proc, r, out = _run(tmp_path, depth, height)
    print(proc.stdout[-3000:], proc.stderr[-3000:])
    assert r['success'], r['reason']
    assert proc.returncode == 0
    assert r['feasible'] and r['planned']                # database, then the planner
    assert r['collisions'] == 0                          # no robot-obstacle contact
    assert not r['fell']
    assert r['min_clearance_m'] > 0.005                  # measured in MuJoCo from the bag
    assert r['min_com_margin_m'] > 0.02                  # CoM inside the support polygon
    assert r['max_com_outside_support_m'] == 0.0
    far = r['request']['near_face_x'] + depth
    assert all(x > far for x in r['final_heel_x_m'].values())  # both feet beyond the box
    assert r['lockstep_misses'] == 0
    assert (out / 'bag' / 'bag_0.mcap').stat().st_size > 1_000_000
    for name in ('fig6_foot_paths.png', 'fig7_components.png', 'com_support.png'):
        assert (out / name).stat().st_size > 10_000


def test_infeasible_is_refused_and_nothing_moves(tmp_path):
    proc, r, _ = _run(tmp_path, 0.05, 0.60)
    assert proc.returncode == 1
    assert not r['success'] and not r['feasible'] and not r['planned']
    assert 'infeasible' in r['reason'] and 'h_max' in r['reason']
    assert r['base_displacement_m'] < 0.002, r['base_displacement_m']
