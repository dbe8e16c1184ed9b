#!/usr/bin/env python3
"""The demo: the step-over of the paper's 50 x 150 mm box, then the pivot of the paper's box.

Each task runs its own graph (sim_bridge, planners, rmc_controller, recorder) and writes an
MCAP bag, report.json and figures under --out/<task>/, then one table of both results is
printed. The pivot uses the paper's values (15 deg turns, 5 deg inclination, D = 50 mm): two
sequences, then the robot steps towards the box with both hands on it, then two more
sequences. The exit code is 0 when both tasks succeeded.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402
from run_dirs import run_dir  # noqa: E402

TASKS = (('stepover', 'stepover.py', ()), ('pivot', 'pivot.py', ('--sequences', '4')))


def _table(out: Path) -> str:
    """One line per task from its report.json."""
    import json
    rows = ['task      success  sim [s]  wall [s]  result']
    for task, _, _ in TASKS:
        path = out / task / 'report.json'
        if not path.exists():
            rows.append(f'{task:9s} -        -        -         no report')
            continue
        r = json.loads(path.read_text())
        if task == 'stepover':
            c = r.get('min_clearance_m')
            detail = (f'contacts {r["collisions"]}, min clearance '
                      f'{c * 1000:.1f} mm' if c is not None else r['reason'])
        else:
            d, p = r.get('object_displacement_m'), r.get('predicted_displacement_m')
            detail = (f'box x {d["x"] * 1000:.0f} mm (rigid {p["x"] * 1000:.0f}), grip '
                      f'{r["grasp_force_mean_n"]:.1f} N' if d and p else r['reason'])
        rows.append(f'{task:9s} {str(r["success"]):8s} {r["sim_duration_s"]:7.1f}  '
                    f'{r["wall_s"]:8.0f}  {detail}')
    return '\n'.join(rows)


def main() -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default=None,
                        help='output directory (default runs/<timestamp>-demo/)')
    args = parser.parse_args()
    project_env.ensure()
    scripts_dir = Path(__file__).resolve().parent
    out, problem = run_dir(args.out, 'demo')
    if problem:
        print(f'demo: {problem}', file=sys.stderr)
        return 2
    code = 0
    for task, script, extra in TASKS:
        print(f'demo: running {task} into {out / task}', flush=True)
        result = subprocess.run([sys.executable, str(scripts_dir / script), *extra,
                                 '--out', str(out / task)])
        code = code or result.returncode
    print(_table(out))
    print(f'demo: done ({"all tasks succeeded" if code == 0 else "a task failed"}); outputs '
          f'in {out}')
    return code


if __name__ == '__main__':
    sys.exit(main())
