"""``--help`` on every node executable prints what the node does and exits without starting
it (no topics, no files written)."""

import subprocess

import pytest

from conftest import REPO_ROOT

EXECUTABLES = [('hrp2_sim_bridge', 'sim_bridge'), ('rmc_controller', 'rmc_controller'),
               ('stepover_planner', 'stepover_planner'), ('pivot_manager', 'pivot_manager'),
               ('feasibility_service', 'feasibility_server'), ('hrp2_bringup', 'recorder')]


@pytest.mark.parametrize('package, exe', EXECUTABLES)
def test_help_exits_without_starting_the_node(tmp_path, package, exe):
    path = REPO_ROOT / 'install' / 'lib' / package / exe
    proc = subprocess.run([str(path), '--help'], cwd=tmp_path, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'Node' in proc.stdout or 'node' in proc.stdout, proc.stdout
    assert '--ros-args' in proc.stdout
    assert list(tmp_path.iterdir()) == []      # nothing written (the recorder's ./bag/)
