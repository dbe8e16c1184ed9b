"""Test configuration: every test runs inside the project environment (scripts/env.sh)."""

import os
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
HELPERS = Path(__file__).resolve().parent / 'helpers'
sys.path.insert(0, str(REPO_ROOT / 'scripts'))
sys.path.insert(0, str(HELPERS))

if os.environ.get('HRP2_PROJECT_ENV') != str(REPO_ROOT):
    raise pytest.UsageError('run the tests through `make test` or after `source scripts/env.sh`')


@pytest.fixture
def graph(tmp_path):
    """A private-domain :class:`hrp2_bringup.graph.Graph` stopped after the test."""
    from hrp2_bringup.graph import Graph
    g = Graph(tmp_path / 'logs', use_sim_time=False)
    yield g
    g.stop()


@pytest.fixture(scope='session')
def task_runs(tmp_path_factory):
    """Every e2e task run, made the first time a test asks (see task_runs):
    key -> (completed process, report, run dir)."""
    from task_runs import run_all
    return run_all(tmp_path_factory.mktemp('task_runs'))


@pytest.fixture(scope='session')
def paper_stepover_run(task_runs):
    """The paper's 50 x 150 mm step-over: (completed process, report, run dir)."""
    from task_runs import PAPER_BOX, stepover_key
    return task_runs[stepover_key(*PAPER_BOX)]
