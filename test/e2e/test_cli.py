"""scripts/hrp2.py drives a running graph: `up` in one process, the client commands from
others (each a fresh process, as a user types them), answers in words, exit statuses."""

import subprocess
import sys

import pytest

from conftest import REPO_ROOT

HRP2 = [sys.executable, str(REPO_ROOT / 'scripts' / 'hrp2.py')]


def _run(*args, timeout=180):
    return subprocess.run([*HRP2, *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize('args, message', [
    (['stepover', '--depth', '0.05'], '--depth and --height together'),
    (['stepover', '--depth', '-1', '--height', '0.1'], '--depth must be a positive number'),
    (['pivot', '--rotation-deg', 'nan'], '--rotation-deg must be 0'),
    (['pivot', '--start-time', '-1'], '--start-time must be 0'),
    (['pivot', '--start-time', 'inf'], '--start-time must be 0'),
    (['reset', '--scenario', 'pivot', '--height', '0.1'], 'belong to the stepover scenario'),
    (['--domain', '500', 'status'], '--domain must be 0..101'),
    (['up', '--timeout', '1'], 'unrecognized arguments'),
])
def test_bad_flags_exit_2_before_anything_starts(args, message):
    proc = _run(*args, timeout=60)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert message in proc.stderr, proc.stderr
    assert 'Traceback' not in proc.stderr


def test_a_client_without_a_graph_says_how_to_start_one():
    proc = _run('--domain', '101', 'feasibility', '--depth', '0.05', '--height', '0.1')
    assert proc.returncode == 1
    assert 'not available' in proc.stderr and 'is the graph up' in proc.stderr, proc.stderr


def test_client_commands_against_a_running_graph(task_runs):
    """The session of ``test/helpers/cli_session.py`` (a background task run): ``up``, then
    each client command as a fresh process, then Ctrl-C to ``up``."""
    from task_runs import CLI_KEY
    _, report, run = task_runs[CLI_KEY]
    assert report['domain'] is not None, report['up']['output']
    done = report['commands']

    def ran(name):
        c = done[name]
        return subprocess.CompletedProcess(c['args'], c['returncode'], c['stdout'],
                                           c['stderr'])
    status = ran('status')
    assert status.returncode == 0, status.stderr
    assert 'scenario stepover' in status.stdout and 'task: none running' in status.stdout
    idle = ran('follow_idle')                        # nothing to follow: says so, ends
    assert idle.returncode == 0 and 'no task is running' in idle.stdout, idle.stdout

    check = ran('feasibility')
    assert check.returncode == 0, check.stdout + check.stderr
    assert 'feasible' in check.stdout and 'h_max' in check.stdout

    plan = ran('dry_run')                            # the box in the scene
    assert plan.returncode == 0, plan.stdout + plan.stderr
    assert 'planned (dry run)' in plan.stdout and 'planned clearance' in plan.stdout

    too_high = ran('too_high')
    assert too_high.returncode == 1, too_high.stdout + too_high.stderr
    assert 'refused' in too_high.stdout

    nothing = ran('cancel_nothing')
    assert nothing.returncode == 1 and 'no step-over is running' in nothing.stdout, nothing.stdout

    other = ran('other_box')                         # not the scene's
    assert other.returncode == 1 and 'is not the one in the scene' in other.stdout, other.stdout

    # after a reset to another box the whole graph starts over, and a step-over runs
    reset = ran('reset')
    assert reset.returncode == 0 and 'done' in reset.stdout, reset.stdout + reset.stderr
    stepover = ran('stepover')
    assert stepover.returncode == 0, stepover.stdout + stepover.stderr
    assert 'SUCCEEDED' in stepover.stdout

    up = report['up']
    assert up['returncode'] == 0, up['output']
    assert 'stopping the graph' in up['output']
    logs = list((run / 'up' / 'logs').glob('*.log'))
    assert logs
    for log in logs:
        assert 'Traceback' not in log.read_text(), log
