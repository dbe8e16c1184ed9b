"""scripts/hrp2.py drives a running graph: `up` in one process, the client commands from
others (each a fresh process, as a user types them), answers in words, exit statuses."""

import re
import subprocess
import sys
import time

import pytest

from conftest import REPO_ROOT

HRP2 = [sys.executable, str(REPO_ROOT / 'scripts' / 'hrp2.py')]


def _run(*args, timeout=180):
    return subprocess.run([*HRP2, *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize('args, message', [
    (['stepover', '--depth', '0.05'], '--depth and --height together'),
    (['stepover', '--depth', '-1', '--height', '0.1'], '--depth must be a positive number'),
    (['pivot', '--rotation-deg', 'nan'], '--rotation-deg must be 0'),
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


@pytest.fixture(scope='module')
def running_graph(tmp_path_factory):
    """`hrp2.py up` for the step-over scenario; its ROS domain id."""
    out = tmp_path_factory.mktemp('up') / 'run'
    proc = subprocess.Popen([*HRP2, 'up', '--scenario', 'stepover', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, domain = [], None
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r'ROS_DOMAIN_ID=(\d+)', line)
        if m:
            domain = m.group(1)
            break
    assert domain is not None, ''.join(lines)
    yield domain
    proc.send_signal(2)
    rest = proc.communicate(timeout=60)[0]
    assert proc.returncode == 0, ''.join(lines) + rest
    assert 'stopping the graph' in rest
    for log in (out / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(), log


def test_client_commands_against_a_running_graph(running_graph):
    d = ['--domain', running_graph]
    status = _run(*d, 'status')
    assert status.returncode == 0, status.stderr
    assert 'scenario stepover' in status.stdout and 'task: none running' in status.stdout
    idle = _run(*d, 'status', '--follow')                # nothing to follow: says so, ends
    assert idle.returncode == 0 and 'no task is running' in idle.stdout, idle.stdout

    check = _run(*d, 'feasibility', '--depth', '0.05', '--height', '0.15')
    assert check.returncode == 0, check.stdout + check.stderr
    assert 'feasible' in check.stdout and 'h_max' in check.stdout

    plan = _run(*d, 'stepover', '--dry-run')           # the box in the scene
    assert plan.returncode == 0, plan.stdout + plan.stderr
    assert 'planned (dry run)' in plan.stdout and 'planned clearance' in plan.stdout

    too_high = _run(*d, 'stepover', '--depth', '0.05', '--height', '0.60', '--dry-run')
    assert too_high.returncode == 1, too_high.stdout + too_high.stderr
    assert 'refused' in too_high.stdout

    nothing = _run(*d, 'cancel')
    assert nothing.returncode == 1 and 'no step-over is running' in nothing.stdout, nothing.stdout

    other = _run(*d, 'stepover', '--depth', '0.05', '--height', '0.10')   # not the scene's
    assert other.returncode == 1 and 'is not the one in the scene' in other.stdout, other.stdout

    # after a reset to another box the whole graph starts over, and a step-over runs
    reset = _run(*d, 'reset', '--scenario', 'stepover', '--height', '0.10')
    assert reset.returncode == 0 and 'done' in reset.stdout, reset.stdout + reset.stderr
    done = _run(*d, 'stepover', '--depth', '0.05', '--height', '0.10', '--wait', timeout=400)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'SUCCEEDED' in done.stdout
