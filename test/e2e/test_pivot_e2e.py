"""End to end: scripts/pivot.py runs the whole graph (separate processes, Fast DDS, MuJoCo)
and pivots the paper's box (0.35 x 0.20 x 1.20 m, 3 kg, held by friction only) with the
paper's values: two sequences (-15 deg at the near-right vertex, +15 deg at the near-left
one), the robot motion phase (the box is then 91 mm ahead, more than D = 50 mm), and two
more sequences that continue the transport; and two sequences at other rotation angles.
report.json is checked against the promises of issue #10 with the sim's own measurements:
the box pose, the wrist F/T sensors, the recorded robot state.
"""

import math

import pytest

from task_runs import (
    OTHER_ROTATIONS_DEG, PIVOT_AGAIN_KEY, PIVOT_KEY, REPEATED_ROTATION_DEG, REPLOT_DIR,
    pivot_key)


def _assert_pivoted(r: dict, checked_sequences: tuple[int, ...]) -> None:
    """The promises every pivot run keeps (report.json ``r``); the footprint is checked
    after each sequence of ``checked_sequences`` (0-based) and at the end."""
    assert r['success'], r['reason']
    # the box's footprint (bottom-face centre, sim pose) within 20 % of the rigid-body
    # prediction after the sequences checked, and at the end, flat on the floor
    after, predicted_after = r['object_after_each_sequence'], r['predicted_after_each_sequence']
    pairs = [(after[i], predicted_after[i]) for i in checked_sequences]
    for measured, predicted in pairs + [(r['object_displacement_m'],
                                         r['predicted_displacement_m'])]:
        assert abs(measured['x'] - predicted['x']) <= 0.2 * abs(predicted['x']), (measured,
                                                                                 predicted)
        assert abs(measured['y'] - predicted['y']) <= 0.2 * abs(predicted['x'])
        assert abs(math.degrees(measured['yaw'] - predicted['yaw'])) < 3.0
    # grip: mean within +-3 N of 25 N per hand while held; contact never lost
    for side in ('l', 'r'):
        assert abs(r['grasp_force'][side]['mean_n'] - 25.0) <= 3.0, r['grasp_force']
    assert r['grasp_force_min_n'] > 1.0
    # the box never tipped over and ends standing flat; the robot never fell; the CoM (from
    # the recorded state) stays inside the hull of the soles on the floor
    assert r['object_max_tilt_deg'] < 10.0 and r['object_final_tilt_deg'] < 2.0
    assert not r['fell']
    assert r['min_com_margin_m'] > 0.01
    # only the palms touch the box (MuJoCo's contacts, every tick): the forearms stay off it
    assert r['collisions'] == 0, r['collision_geoms']
    # the static balancing point (from the measured CoM and wrist forces) stays within
    # 10 mm of its reference at every instant the box is held (runs repeat bit for bit:
    # 4 x 15 deg 9.3 mm, 2 x 10 deg 8.6 mm, 2 x 5 deg 8.8 mm on 2026-12-25)
    assert r['sbp_error_max_m'] <= 0.010, (r['sbp_error_max_m'], r['sbp_error_p95_m'])
    assert r['lockstep_misses'] == 0
    assert r['recorder_exit_code'] == 0    # the bag closed by the recorder itself


def test_paper_pivot_two_sequences_steps_with_the_hands_on_the_box_two_more(task_runs):
    proc, r, out = task_runs[PIVOT_KEY]
    assert proc.returncode == 0
    # after the paper's two sequences (90.6 mm forward predicted) and after all four (181.2)
    _assert_pivoted(r, (1, 3))
    # >= 10 N on both wrists while the robot steps with its hands on the box
    assert r['grasp_force_min_motion_phase_n'] >= 10.0, r['grasp_force']
    assert r['steps_taken'] == 2      # after the second sequence: left foot, then right foot
    for name in ('pivot_footprints.png', 'pivot_grasp_forces.png', 'pivot_balance.png'):
        assert (out / name).stat().st_size > 10_000
    # the bag alone gives the same numbers and figures (scripts/replay.py --check and --plot,
    # run in the background after the run: task_runs)
    check = task_runs.follow_up(PIVOT_KEY, 'check')
    assert check.returncode == 0 and 'object_displacement_m.x' in check.stdout, check.stderr
    assert 'DIFFERS' not in check.stdout
    plot = task_runs.follow_up(PIVOT_KEY, 'plot')
    assert plot.returncode == 0, plot.stderr
    import matplotlib.image as mpimg
    import numpy as np
    for name in ('pivot_footprints.png', 'pivot_grasp_forces.png', 'pivot_balance.png'):
        assert np.array_equal(mpimg.imread(out / name), mpimg.imread(out / REPLOT_DIR / name))


@pytest.mark.parametrize('rotation_deg', OTHER_ROTATIONS_DEG)
def test_two_sequences_at_other_rotation_angles(task_runs, rotation_deg):
    proc, r, _ = task_runs[pivot_key(rotation_deg)]
    assert proc.returncode == 0
    assert (r['request']['sequences'], r['request']['rotation_deg']) == (2, rotation_deg)
    _assert_pivoted(r, (1,))
    assert r['steps_taken'] == 0      # no sequence follows the second: nothing to step for


def _commands_and_warnings(out) -> tuple[dict, list[str]]:
    """The run's /joint_commands (header stamp [ns] -> positions) from its bag, and the
    pivot manager's log lines that say the run will not repeat."""
    from hrp2_tasks.run_statistics import read_topics
    bag = read_topics(out / 'bag' / 'bag_0.mcap', ['/joint_commands'])
    commands = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: tuple(m.position)
                for m in bag['/joint_commands']}
    warnings = [line for log in (out / 'logs').glob('pivot_manager*')
                for line in log.read_text().splitlines() if 'not repeat bit for bit' in line]
    return commands, warnings


def test_a_pivot_run_repeats_bit_for_bit(task_runs):
    """Two runs of the same pivot (the whole graph, started afresh each time) command the
    same joint positions at every tick of the task: its start (pivot.py --start-time), its
    inputs (the sim's messages at fixed stamps) and each handover between pieces are set in
    simulated time, not by when a message happened to arrive."""
    (_, first, out), (_, again, out_again) = task_runs[pivot_key(REPEATED_ROTATION_DEG)], \
        task_runs[PIVOT_AGAIN_KEY]
    assert first['success'] and again['success']
    (a, warned), (b, warned_again) = _commands_and_warnings(out), \
        _commands_and_warnings(out_again)
    assert not warned + warned_again     # every input and handover came in time
    common = sorted(set(a) & set(b))
    # the bags end when each graph was stopped; both hold the whole task
    end_ns = round(1e9 * min(first['execution_end_s'], again['execution_end_s']))
    assert common[0] == 0 and common[-1] >= end_ns
    differing = [t for t in common if a[t] != b[t]]
    assert not differing, f'{len(differing)} ticks differ, the first at {differing[0] * 1e-9} s'
    for key in ('sbp_error_max_m', 'sbp_error_p95_m', 'min_com_margin_m', 'grasp_force',
                'object_after_each_sequence'):
        assert first[key] == again[key], key
