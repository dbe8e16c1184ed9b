"""Where a task script writes its run (``--out``): one rule for every script."""

from __future__ import annotations

import time
from pathlib import Path

import project_env


def run_dir(out: str | None, task: str) -> tuple[Path, str]:
    """The run directory and a problem ('' when usable).

    Default: ``runs/<timestamp>-<task>/`` in the repository. A given ``--out`` must be new
    or empty, so that a run never mixes its bag, report and figures with another's.
    """
    path = Path(out) if out else (project_env.REPO_ROOT / 'runs'
                                  / time.strftime(f'%Y%m%d-%H%M%S-{task}'))
    if path.exists() and not path.is_dir():
        return path, f'--out {path} is a file; give a new or empty directory'
    if path.is_dir() and any(path.iterdir()):
        return path, f'--out {path} is not empty (it holds another run?); give a new or empty directory'
    return path, ''
