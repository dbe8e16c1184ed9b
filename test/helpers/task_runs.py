"""Task script runs for the e2e tests, all made the first time a test asks (session fixture
``task_runs`` in conftest): the paper's step-over (the step-over e2e checks it, the replay tests read its bag
back), the step-overs at the envelope's edge, and the pivot.

They run one after another (AT_ONCE = 1). Three at a time was faster (271 s against 321 s
in one window) but not safe: in one clean-clone run the pivot had a lockstep miss (the sim
waited more than 0.5 s for a command) and the paper step-over's bag no longer re-simulated
bit-identically (first difference at 45.15 s).
"""

import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[2] / 'scripts'
STEPOVER = SCRIPTS / 'stepover.py'
PIVOT = SCRIPTS / 'pivot.py'
PAPER_BOX = (0.05, 0.15)    # depth, height [m]
EDGE_BOXES = [(0.02, 0.21), (0.05, 0.20), (0.11, 0.16)]   # besides the paper's
PIVOT_SEQUENCES = 4         # the paper's two, the robot motion phase, two more
AT_ONCE = 1                 # graphs running at the same time (see above)


def stepover_key(depth: float, height: float) -> str:
    return f'stepover {depth} x {height}'


PIVOT_KEY = f'pivot {PIVOT_SEQUENCES} sequences'


def _stepover_args(depth: float, height: float) -> list[str]:
    return [str(STEPOVER), '--depth', str(depth), '--height', str(height)]


def _commands() -> dict:
    """key -> the script's arguments (longest first: the pool ends sooner)."""
    out = {PIVOT_KEY: [str(PIVOT), '--sequences', str(PIVOT_SEQUENCES)]}
    for depth, height in [PAPER_BOX] + EDGE_BOXES:
        out[stepover_key(depth, height)] = _stepover_args(depth, height)
    return out


def run_script(args: list[str], out: Path, timeout_s: float = 900.0):
    """One task script into ``out``; (completed process, report, run dir)."""
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, *args, '--out', str(out)], capture_output=True,
                          text=True, timeout=timeout_s)
    print(f'--- {" ".join(Path(a).name for a in args)}: {time.monotonic() - t0:.0f} s\n',
          proc.stdout[-3000:], proc.stderr[-3000:])
    report = json.loads((out / 'report.json').read_text())
    return proc, report, out


def run_stepover(out, depth, height):
    """scripts/stepover.py for one box; (completed process, report, run dir)."""
    return run_script(_stepover_args(depth, height), out)


def run_all(base: Path) -> dict:
    """Every run of :func:`_commands`, :data:`AT_ONCE` at a time; key -> (completed process,
    report, run dir)."""
    commands = _commands()
    with ThreadPoolExecutor(max_workers=AT_ONCE) as pool:
        futures = {key: pool.submit(run_script, args, base / key.replace(' ', '_'))
                   for key, args in commands.items()}
        return {key: future.result() for key, future in futures.items()}
