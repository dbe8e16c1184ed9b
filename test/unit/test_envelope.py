"""scripts/envelope.py: its flags are checked before anything starts, and its sweep puts the
database and the planner side by side (no graph: the executed part runs in the e2e suite's
step-over cases)."""

import subprocess
import sys

import pytest

from conftest import REPO_ROOT

SCRIPT = REPO_ROOT / 'scripts' / 'envelope.py'


@pytest.mark.parametrize('flags, message', [
    (['--depths', 'a,b'], 'comma-separated numbers'),
    (['--depths', ''], 'at least one depth'),
    (['--depths', '0.05,-0.1'], 'must be in (0, 0.5]'),
    (['--execute-depths', '0.9'], 'must be in (0, 0.5]'),
    (['--height-step', '0'], '--height-step must be in'),
    (['--max-height', 'nan'], '--max-height must be in'),
])
def test_bad_flags_are_refused_before_anything_runs(flags, message, tmp_path):
    proc = subprocess.run([sys.executable, str(SCRIPT), *flags, '--out', str(tmp_path / 'o')],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert not (tmp_path / 'o').exists()


def test_the_planner_executes_what_the_database_promises():
    """Issue #11: of the boxes the database calls feasible with 10 mm to spare, at least 95 %
    plan (a grid over the database's whole envelope, every 20 mm in depth and height), and
    every refusal names the number that failed."""
    from envelope import consistency, sweep
    depths = [0.01, 0.03, 0.05, 0.07, 0.09, 0.11, 0.13, 0.15]
    heights = [round(0.02 * i, 3) for i in range(1, 10)]
    points = sweep(depths, heights, progress=lambda _: None)
    kept, promised = consistency(points)
    assert promised > 40
    assert kept >= 0.95 * promised, [(p['depth_m'], p['height_m'], p['reason'][:200])
                                     for p in points if p['db_feasible'] and not p['planned']]
    assert all(p['planned'] or any(c.isdigit() for c in p['reason']) for p in points)


def test_sweep_sets_the_database_beside_the_planner():
    from envelope import first_refusal, planned_edge, sweep
    points = sweep([0.05], [0.05, 0.10, 0.40, 0.60], progress=lambda _: None)
    by_height = {p['height_m']: p for p in points}
    assert by_height[0.05]['planned'] and by_height[0.05]['db_feasible']
    assert by_height[0.05]['planned_clearance_m'] >= 0.015          # the planner's margin
    assert not by_height[0.60]['db_feasible'] and not by_height[0.60]['planned']
    assert 'infeasible' in by_height[0.60]['reason']
    # every refusal names the number that failed
    assert all(p['planned'] or any(c.isdigit() for c in p['reason']) for p in points)
    edge = planned_edge(points, 0.05)
    assert edge == max(h for h, p in by_height.items() if p['planned'])
    refusal = first_refusal(points, 0.05)
    assert refusal['height_m'] > edge and not refusal['planned']
