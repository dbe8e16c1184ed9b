"""The parameter files in hrp2_bringup/config/ hold every parameter of their node at its
default (regenerate with hrp2_description.parameters.params_file_text when a table changes)."""

import importlib

import pytest
import yaml

from conftest import REPO_ROOT

NODES = [('sim_bridge', 'hrp2_sim_bridge.sim_bridge_node'),
         ('rmc_controller', 'rmc_controller.rmc_controller_node'),
         ('pivot_manager', 'pivot_manager.pivot_manager_node'),
         ('feasibility_server', 'feasibility_service.feasibility_server_node'),
         ('recorder', 'hrp2_bringup.recorder_node')]


@pytest.mark.parametrize('exe, module', NODES)
def test_parameter_file_matches_the_node_table(exe, module):
    table = importlib.import_module(module).PARAMETERS
    path = REPO_ROOT / 'src' / 'hrp2_bringup' / 'config' / f'{exe}.yaml'
    values = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    assert list(values) == [p.name for p in table]
    for p in table:
        assert p.check(values[p.name]) == p.default, p.name
