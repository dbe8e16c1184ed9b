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


def _takes_task_runs(item) -> bool:
    return 'task_runs' in getattr(item, 'fixturenames', ())


# the modules of the tests that take the task runs, in the order of the runs they read
# (task_runs._commands): each test waits for its runs only, the background goes on
TASK_RUN_MODULES = ('test_replay.py', 'test_pivot_e2e.py', 'test_stepover.py', 'test_cli.py')


def pytest_collection_modifyitems(items):
    """The tests marked ``wall_clock`` (they assert wall-clock latencies) first, on a quiet
    machine; then the others that do not take the task runs, while those run in the
    background (task_runs.BackgroundRuns); then the tests that take them."""
    def group(item) -> tuple[int, int]:
        if _takes_task_runs(item):
            name = Path(str(item.fspath)).name
            return 2, TASK_RUN_MODULES.index(name) if name in TASK_RUN_MODULES else 99
        return (0 if item.get_closest_marker('wall_clock') else 1), 0
    items.sort(key=group)       # stable: each group keeps its collection order


@pytest.fixture(scope='session')
def background_task_runs(request, tmp_path_factory):
    """The task runs when a selected test takes them (else None), stopped at the end."""
    from task_runs import BackgroundRuns
    runs = None
    if any(_takes_task_runs(i) for i in request.session.items):
        runs = BackgroundRuns(tmp_path_factory.mktemp('task_runs'))
    yield runs
    if runs is not None:
        runs.stop()


@pytest.fixture(autouse=True)
def _task_runs_start_after_the_wall_clock_tests(request, background_task_runs):
    if background_task_runs is not None and not request.node.get_closest_marker('wall_clock'):
        background_task_runs.start()


@pytest.fixture(scope='session')
def task_runs(background_task_runs):
    """Every e2e task run (see task_runs): key -> (completed process, report, run dir)."""
    return background_task_runs.results()


@pytest.fixture(scope='session')
def paper_stepover_run(task_runs):
    """The paper's 50 x 150 mm step-over: (completed process, report, run dir)."""
    from task_runs import PAPER_BOX, stepover_key
    return task_runs[stepover_key(*PAPER_BOX)]
