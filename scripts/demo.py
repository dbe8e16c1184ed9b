#!/usr/bin/env python3
"""The demo: the step-over of the paper's 50 x 150 mm box, then the two-sequence pivot.

Each task runs its own graph (sim_bridge, planners, rmc_controller, recorder) and writes
an MCAP bag, report.json and figures under --out. Until the task scripts exist, the demo
says what is missing and exits with code 2.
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
    missing = [(task, issue) for task, script, issue in TASK_SCRIPTS
               if not (scripts_dir / script).exists()]
    if missing:
        for task, issue in missing:
            print(f'demo: the {task} task is not implemented yet ({issue})', file=sys.stderr)
        return 2
    out = Path(args.out or project_env.REPO_ROOT / 'runs' / time.strftime('%Y%m%d-%H%M%S-demo'))
    code = 0
    for task, script, _ in TASK_SCRIPTS:
        print(f'demo: running {task}', flush=True)
        result = subprocess.run([sys.executable, str(scripts_dir / script),
                                 '--out', str(out / task)])
        code = code or result.returncode
    return code


if __name__ == '__main__':
    sys.exit(main())
