"""The scripts a user runs as commands: every ``scripts/*`` with a ``#!`` line is executable
(``scripts/hrp2.py up`` in the README once met "Permission denied" on a fresh clone), and every
``scripts/<name>`` the README and docs/ show at the start of a command line exists and is
executable; scripts/pivot.py refuses bad flags before it starts anything."""

import os
import re
import subprocess
import sys

import pytest

from conftest import REPO_ROOT

SCRIPTS = REPO_ROOT / 'scripts'


def test_every_script_with_a_shebang_is_executable():
    with_shebang = [p for p in SCRIPTS.iterdir()
                    if p.is_file() and p.read_bytes().startswith(b'#!')]
    assert len(with_shebang) >= 10
    not_executable = [p.name for p in with_shebang if not os.access(p, os.X_OK)]
    assert not_executable == []


def test_the_commands_the_docs_show_exist_and_are_executable():
    texts = [REPO_ROOT / 'README.md', *sorted((REPO_ROOT / 'docs').glob('*.md'))]
    commands = {m for t in texts for m in re.findall(r'^\s*(scripts/[\w.]+)', t.read_text(),
                                                      re.MULTILINE)}
    assert 'scripts/hrp2.py' in commands and 'scripts/pivot.py' in commands
    for command in sorted(commands):
        path = REPO_ROOT / command
        assert path.is_file(), command
        if command != 'scripts/env.sh':          # sourced, not run
            assert os.access(path, os.X_OK), command


@pytest.mark.parametrize('args, message', [
    (['--start-time', '-1'], '--start-time must be 0 or a positive number'),
    (['--start-time', 'nan'], '--start-time must be 0 or a positive number'),
    (['--sequences', '0', '--start-time', '20'], '--sequences must be at least 1'),
    (['--rotation-deg', 'inf', '--start-time', '0'], '--rotation-deg must be a positive'),
])
def test_pivot_py_refuses_bad_flags_before_anything_starts(tmp_path, args, message):
    out = tmp_path / 'run'
    proc = subprocess.run([sys.executable, str(SCRIPTS / 'pivot.py'), *args, '--out', str(out)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert message in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr
    assert not out.exists()          # no run directory, no graph
