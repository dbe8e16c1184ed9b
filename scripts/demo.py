#!/usr/bin/env python3
"""The demo: the step-over of the paper's 50 x 150 mm box, then the two-sequence pivot.

Each task runs its own graph (sim_bridge, planners, rmc_controller, recorder) and writes
an MCAP bag, report.json and figures under --out/<task>/. A task whose script does not exist
yet (the pivot, until its issue lands) is announced and skipped; the exit code is 0 when
every task that ran succeeded.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402

TASK_SCRIPTS = (('stepover', 'stepover.py', 'issue #6'), ('pivot', 'pivot.py', 'pivot issue'))


def main() -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default=None,
                        help='output directory (default runs/<timestamp>-demo/)')
    args = parser.parse_args()
    project_env.ensure()
    scripts_dir = Path(__file__).resolve().parent
    out = Path(args.out or project_env.REPO_ROOT / 'runs' / time.strftime('%Y%m%d-%H%M%S-demo'))
    code, skipped = 0, []
    for task, script, issue in TASK_SCRIPTS:
        if not (scripts_dir / script).exists():
            print(f'demo: the {task} task is not implemented yet ({issue}); skipped',
                  file=sys.stderr, flush=True)
            skipped.append(task)
            continue
        print(f'demo: running {task} into {out / task}', flush=True)
        result = subprocess.run([sys.executable, str(scripts_dir / script),
                                 '--out', str(out / task)])
        code = code or result.returncode
    print(f'demo: done ({"all tasks succeeded" if code == 0 else "a task failed"}'
          f'{"; skipped: " + ", ".join(skipped) if skipped else ""}); outputs in {out}')
    return code


if __name__ == '__main__':
    sys.exit(main())
