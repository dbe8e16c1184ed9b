"""What the task scripts share: where a run goes (``--out``, one rule for every script) and
how a run ends on Ctrl-C."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path
from typing import Callable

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


def exit_status(main: Callable[[], int], name: str) -> int:
    """``main()``'s exit status; on Ctrl-C (SIGINT) 130, once the ``with Graph`` inside it
    has stopped every node (the recorder last, so the bag is closed).

    A SIGINT that lands while rclpy's C++ layer converts a message comes out of it as a
    ``RuntimeError`` ('Unable to convert call argument ...', seen here in one run of the
    Ctrl-C test), not as ``KeyboardInterrupt``: any exception after a SIGINT counts as it.
    """
    interrupted = []

    def on_sigint(signum, frame):
        interrupted.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)
    try:
        return main()
    except KeyboardInterrupt:
        pass
    except Exception:
        if not interrupted:
            raise
    print(f'{name}: interrupted; every node of the graph was stopped', file=sys.stderr,
          flush=True)
    return 130
