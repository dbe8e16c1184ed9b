"""``--help`` on every node executable prints what the node does and its parameter table and
exits without starting it (no topics, no files written); a parameter value the node cannot
use ends it with one line naming the valid values and exit status 2, no traceback."""

import importlib
import subprocess

import pytest

from conftest import REPO_ROOT

EXECUTABLES = [('hrp2_sim_bridge', 'sim_bridge', 'hrp2_sim_bridge.sim_bridge_node'),
               ('rmc_controller', 'rmc_controller', 'rmc_controller.rmc_controller_node'),
               ('stepover_planner', 'stepover_planner', 'stepover_planner.stepover_planner_node'),
               ('pivot_manager', 'pivot_manager', 'pivot_manager.pivot_manager_node'),
               ('feasibility_service', 'feasibility_server',
                'feasibility_service.feasibility_server_node'),
               ('hrp2_bringup', 'recorder', 'hrp2_bringup.recorder_node')]


def _exe(package, exe):
    return str(REPO_ROOT / 'install' / 'lib' / package / exe)


@pytest.mark.parametrize('package, exe, module', EXECUTABLES)
def test_help_exits_without_starting_the_node(tmp_path, package, exe, module):
    proc = subprocess.run([_exe(package, exe), '--help'], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'Node' in proc.stdout or 'node' in proc.stdout, proc.stdout
    assert '--ros-args' in proc.stdout
    for param in getattr(importlib.import_module(module), 'PARAMETERS', ()):
        assert f'  {param.name} ' in proc.stdout, (param.name, proc.stdout)
    assert list(tmp_path.iterdir()) == []      # nothing written (the recorder's ./bag/)


BAD_PARAMETERS = [
    ('hrp2_sim_bridge', 'sim_bridge', 'scenario:=bogus', 'one of stand, stepover, pivot'),
    ('hrp2_sim_bridge', 'sim_bridge', 'lockstep_timeout_s:=-5.0', '0.01 to 60 s'),
    ('hrp2_sim_bridge', 'sim_bridge', 'obstacle_height:=nan', '0.005 to 1 m'),
    ('hrp2_sim_bridge', 'sim_bridge', 'lockstep:=3', 'must be of type bool'),
    ('rmc_controller', 'rmc_controller', 'command_subscribers:=-1', '0 to 100'),
    ('pivot_manager', 'pivot_manager', 'object_height:=0.0', '0.1 to 2 m'),
    ('hrp2_bringup', 'recorder', 'queue_depth:=0', '10 to 1e+06 messages'),
]


@pytest.mark.parametrize('package, exe, override, valid', BAD_PARAMETERS)
def test_a_bad_parameter_is_refused_in_one_line(tmp_path, package, exe, override, valid):
    proc = subprocess.run([_exe(package, exe), '--ros-args', '-p', override], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert 'Traceback' not in proc.stderr, proc.stderr
    name = override.split(':=')[0]
    assert f'parameter {name}' in proc.stderr and valid in proc.stderr, proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_an_integer_for_a_double_parameter_is_taken(tmp_path):
    """``-p obstacle_height:=1`` (written without a decimal point) is the double 1.0: the
    node starts (and is stopped here after its first state)."""
    proc = subprocess.Popen([_exe('hrp2_sim_bridge', 'sim_bridge'), '--ros-args', '-p',
                             'scenario:=stepover', '-p', 'obstacle_height:=1'], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out = proc.stdout.readline()
    finally:
        proc.terminate()
        rest = proc.communicate(timeout=30)[0]
    # started with the value taken (a SIGTERM this early, while rclpy is still building the
    # node, can make rclpy print 'Exception ignored in __del__' lines: not what this checks)
    assert 'scenario stepover' in out, out + rest
    assert 'parameter' not in out + rest, out + rest
