#!/usr/bin/env python3
"""A user's session with scripts/hrp2.py, run as one of the e2e task runs (in the
background, see task_runs): ``hrp2.py up`` for the step-over scenario in one process, the
client commands of :data:`COMMANDS` one after another, each a fresh process as a user types
them, then Ctrl-C to ``up``. Writes ``report.json`` into ``--out``: each command's
arguments, exit status and output, and ``up``'s; ``test_cli.py`` checks them.

Usage: cli_session.py --out DIR
"""

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

HRP2 = [sys.executable, str(Path(__file__).resolve().parents[2] / 'scripts' / 'hrp2.py')]

# name -> (arguments after --domain, timeout [s]); in this order
COMMANDS = {
    'status': (['status'], 180),
    'follow_idle': (['status', '--follow'], 180),     # nothing to follow: says so, ends
    'feasibility': (['feasibility', '--depth', '0.05', '--height', '0.15'], 180),
    'dry_run': (['stepover', '--dry-run'], 180),      # the box in the scene
    'too_high': (['stepover', '--depth', '0.05', '--height', '0.60', '--dry-run'], 180),
    'cancel_nothing': (['cancel'], 180),
    'other_box': (['stepover', '--depth', '0.05', '--height', '0.10'], 180),  # not the scene's
    # after a reset to another box the whole graph starts over, and a step-over runs
    'reset': (['reset', '--scenario', 'stepover', '--height', '0.10'], 180),
    'stepover': (['stepover', '--depth', '0.05', '--height', '0.10', '--wait'], 400),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, required=True)
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    report: dict = {'commands': {}}
    up = subprocess.Popen([*HRP2, 'up', '--scenario', 'stepover', '--out', str(out / 'up')],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, domain = [], None
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        line = up.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r'ROS_DOMAIN_ID=(\d+)', line)
        if m:
            domain = m.group(1)
            break
    report['domain'] = domain
    if domain is not None:
        for name, (args, timeout) in COMMANDS.items():
            t0 = time.monotonic()
            proc = subprocess.run([*HRP2, '--domain', domain, *args], capture_output=True,
                                  text=True, timeout=timeout)
            report['commands'][name] = {'args': args, 'returncode': proc.returncode,
                                        'stdout': proc.stdout, 'stderr': proc.stderr,
                                        'seconds': time.monotonic() - t0}
            print(f'{name}: exit {proc.returncode} in {time.monotonic() - t0:.1f} s',
                  flush=True)
    up.send_signal(2)
    try:
        rest = up.communicate(timeout=60)[0]
    except subprocess.TimeoutExpired:
        up.kill()
        rest = up.communicate()[0] + '\n(up did not stop within 60 s of Ctrl-C: killed)'
    report['up'] = {'returncode': up.returncode, 'output': ''.join(lines) + rest}
    (out / 'report.json').write_text(json.dumps(report, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
