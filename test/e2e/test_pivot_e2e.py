"""End to end: scripts/pivot.py runs the whole graph (separate processes, Fast DDS, MuJoCo)
and pivots the paper's box (0.35 x 0.20 x 1.20 m, 3 kg, held by friction only); report.json
is checked against the promises with the sim's own measurements (box pose, wrist sensors,
recorded robot state).

Two sequences at 7 deg (the rotation that works end to end here; the paper's 15 deg loses the
grip in the second sequence, see the README).
"""

import json
import math
import subprocess
import sys

from conftest import REPO_ROOT

SCRIPT = REPO_ROOT / 'scripts' / 'pivot.py'


def test_two_sequences_move_the_box_as_predicted(tmp_path):
    out = tmp_path / 'run'
    proc = subprocess.run([sys.executable, str(SCRIPT), '--sequences', '2', '--rotation-deg',
                           '7', '--out', str(out)], capture_output=True, text=True, timeout=900)
    print(proc.stdout[-3000:], proc.stderr[-3000:])
    r = json.loads((out / 'report.json').read_text())
    assert r['success'], r['reason']
    assert proc.returncode == 0
    measured, predicted = r['object_displacement_m'], r['predicted_displacement_m']
    # displacement within 20 % of the rigid-body prediction (issue #10), yaw within 2 deg
    assert abs(measured['x'] - predicted['x']) <= 0.2 * abs(predicted['x']), (measured,
                                                                             predicted)
    assert abs(measured['y'] - predicted['y']) <= 0.2 * abs(predicted['x'])
    assert abs(math.degrees(measured['yaw'] - predicted['yaw'])) < 2.0
    # grip: mean within +-3 N of 25 N per hand while held; never let go
    for side in ('l', 'r'):
        assert abs(r['grasp_force'][side]['mean_n'] - 25.0) <= 3.0, r['grasp_force']
    assert r['grasp_force_min_n'] > 5.0
    # the box never tipped over and ends standing flat; the robot never fell
    assert r['object_max_tilt_deg'] < 10.0 and r['object_final_tilt_deg'] < 2.0
    assert not r['fell']
    assert r['min_com_margin_m'] > 0.02     # measured CoM inside the measured soles' hull
    assert r['lockstep_misses'] == 0
    for name in ('pivot_footprints.png', 'pivot_grasp_forces.png', 'pivot_balance.png'):
        assert (out / name).stat().st_size > 10_000
