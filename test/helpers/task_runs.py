"""Task script runs for the e2e tests (the session fixture ``paper_stepover_run`` in
conftest runs the paper's step-over once: the step-over e2e checks it, the replay tests read
its bag back)."""

import json
import subprocess
import sys
from pathlib import Path

STEPOVER = Path(__file__).resolve().parents[2] / 'scripts' / 'stepover.py'
PAPER_BOX = (0.05, 0.15)    # depth, height [m]


def run_stepover(out, depth, height):
    """scripts/stepover.py for one box; (completed process, report, run dir)."""
    proc = subprocess.run([sys.executable, str(STEPOVER), '--depth', str(depth), '--height',
                           str(height), '--out', str(out)], capture_output=True, text=True,
                          timeout=900)
    print(proc.stdout[-3000:], proc.stderr[-3000:])
    report = json.loads((out / 'report.json').read_text())
    return proc, report, out
