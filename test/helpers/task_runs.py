"""Task script runs for the e2e tests (session fixture ``task_runs`` in conftest): the
paper's step-over (the step-over e2e checks it, the replay tests read its bag back), the
step-overs at the envelope's edge, a step-over refused as infeasible, the paper's pivot
continued (four sequences), two sequences at other rotation angles (one of them twice), and a user's session
with ``scripts/hrp2.py`` against a running graph (``cli_session.py``; in the foreground it
kept the tests' stream 45 s longer while the background idled at the end).

Some runs have follow-ups: ``scripts/replay.py`` on the run's bag (``--check``, ``--plot``,
``--resim``), run in the background right after the run, so that the tests that read their
output (``TaskRuns.follow_up``) do not decode the bag at the end of the suite, when the
background is done and one core would idle.

They run one after another, in a background thread (:class:`BackgroundRuns`) that conftest
starts after the tests marked ``wall_clock`` (they assert wall-clock latencies and run
first, on a quiet machine), while the tests that need neither them nor a quiet machine run
in the foreground; the tests that take them come last. The background adds one graph to
what the foreground runs. Three task runs at a time were not safe: in one clean-clone run
the pivot had a lockstep miss (the sim waited more than 0.5 s for a command) and the paper
step-over's bag no longer re-simulated bit-identically (first difference at 45.15 s).
"""

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[2] / 'scripts'
CLI_SESSION = Path(__file__).resolve().parent / 'cli_session.py'
STEPOVER = SCRIPTS / 'stepover.py'
PIVOT = SCRIPTS / 'pivot.py'
REPLAY = SCRIPTS / 'replay.py'
REPLOT_DIR = 'replot'        # where the --plot follow-up draws, inside the run dir
PAPER_BOX = (0.05, 0.15)    # depth, height [m]
EDGE_BOXES = [(0.02, 0.21), (0.05, 0.20), (0.11, 0.16)]   # besides the paper's
INFEASIBLE_BOX = (0.05, 0.60)   # refused: nothing moves
PIVOT_SEQUENCES = 4         # the paper's two, the robot motion phase, two more
OTHER_ROTATIONS_DEG = (10.0, 5.0)   # two sequences each, besides the paper's 15 deg
REPEATED_ROTATION_DEG = 5.0         # that pivot is run twice: runs repeat bit for bit


def stepover_key(depth: float, height: float) -> str:
    return f'stepover {depth} x {height}'


PIVOT_KEY = f'pivot {PIVOT_SEQUENCES} sequences'
PIVOT_AGAIN_KEY = f'pivot 2 x {REPEATED_ROTATION_DEG:g} deg again'
CLI_KEY = 'hrp2.py session'


def pivot_key(rotation_deg: float) -> str:
    return f'pivot 2 x {rotation_deg:g} deg'


def _stepover_args(depth: float, height: float) -> list[str]:
    return [str(STEPOVER), '--depth', str(depth), '--height', str(height)]


def _replay_args(out: Path, mode: str) -> list[str]:
    """scripts/replay.py's arguments for the follow-up ``mode`` of the run in ``out``."""
    extra = {'check': ['--check'], 'plot': ['--plot', str(out / REPLOT_DIR)],
             'resim': ['--resim']}[mode]
    return [str(REPLAY), str(out), *extra]


def _commands() -> dict:
    """key -> (the script's arguments, the modes of its replay.py follow-ups), in the order
    the tests take them (conftest: the replay tests read the paper step-over's bag and run
    first, while the background goes on with the rest)."""
    paper = stepover_key(*PAPER_BOX)
    out = {paper: (_stepover_args(*PAPER_BOX), ('check', 'plot', 'resim')),
           PIVOT_KEY: ([str(PIVOT), '--sequences', str(PIVOT_SEQUENCES)], ('check', 'plot'))}
    for rotation in OTHER_ROTATIONS_DEG:
        out[pivot_key(rotation)] = ([str(PIVOT), '--sequences', '2', '--rotation-deg',
                                     str(rotation)], ())
    out[PIVOT_AGAIN_KEY] = out[pivot_key(REPEATED_ROTATION_DEG)]
    for depth, height in EDGE_BOXES + [INFEASIBLE_BOX]:
        out[stepover_key(depth, height)] = (_stepover_args(depth, height), ())
    out[CLI_KEY] = ([str(CLI_SESSION)], ())
    return out


class _Stopped(Exception):
    """The background runs were stopped before this one started."""


def run_script(args: list[str], out: Path, timeout_s: float = 900.0, started=None,
               log=print):
    """One task script into ``out``: (completed process, report, run dir). ``started`` is
    called with the Popen (so that it can be stopped); ``log`` takes the summary (the time
    and the script's output tails)."""
    t0 = time.monotonic()
    popen = subprocess.Popen([sys.executable, *args, '--out', str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if started is not None:
        started(popen)
    try:
        stdout, stderr = popen.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        popen.send_signal(signal.SIGINT)     # the scripts stop their graph on SIGINT
        stdout, stderr = popen.communicate(timeout=60)
    proc = subprocess.CompletedProcess(popen.args, popen.returncode, stdout, stderr)
    log(f'--- {" ".join(Path(a).name for a in args)}: {time.monotonic() - t0:.0f} s\n'
        f'{stdout[-3000:]}\n{stderr[-3000:]}')
    report = json.loads((out / 'report.json').read_text())
    return proc, report, out


class TaskRuns(dict):
    """key -> (completed process, report, run dir); a run that failed raises when asked for.
    ``follow_ups``: (key, mode) -> the follow-up's completed process (or its exception).
    Asking for a run waits until it and its follow-ups are done (``wait(key)``), not for
    the runs after it."""

    def __init__(self, wait=lambda key: None):
        super().__init__()
        self.follow_ups: dict = {}
        self._wait = wait

    def __getitem__(self, key):
        self._wait(key)
        value = super().__getitem__(key)
        if isinstance(value, Exception):
            raise RuntimeError(f'the task run {key!r} failed: {value!r}') from value
        return value

    def follow_up(self, key: str, mode: str) -> subprocess.CompletedProcess:
        """The replay.py follow-up ``mode`` of the run ``key`` (its output printed; no
        traceback in it)."""
        self[key]                                    # the run itself raises first
        value = self.follow_ups.get((key, mode), KeyError((key, mode)))
        if isinstance(value, Exception):
            raise RuntimeError(f'the follow-up {mode!r} of {key!r} failed: {value!r}') \
                from value
        print(value.stdout[-3000:], value.stderr[-3000:])
        assert 'Traceback' not in value.stdout + value.stderr
        return value


class BackgroundRuns:
    """Every run of :func:`_commands`, one after another on a thread of its own (their
    summaries kept, not printed into whichever test runs meanwhile); :meth:`results` waits
    for them, :meth:`stop` interrupts the one running and skips the rest."""

    def __init__(self, base: Path):
        self._base = base
        self._results = TaskRuns(self._wait_for)
        self._commands = _commands()
        self._done = {key: threading.Event() for key in self._commands}
        self._logs: list[str] = []
        self._popen = None
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run_all, name='task runs', daemon=True)

    def start(self) -> None:
        """Start the runs (again: nothing happens)."""
        if self._thread.ident is None:
            self._thread.start()

    def _started(self, popen) -> None:
        self._popen = popen
        if self._stopping.is_set():
            popen.send_signal(signal.SIGINT)

    def _run_all(self) -> None:
        try:
            for key, (args, follow_ups) in self._commands.items():
                self._run_one(key, args, follow_ups)
                self._done[key].set()
        finally:      # whatever happened, nobody waits for ever
            for key, done in self._done.items():
                if not done.is_set():
                    self._results.setdefault(key, _Stopped(key))
                    done.set()

    def _run_one(self, key: str, args: list[str], follow_ups: tuple) -> None:
        if self._stopping.is_set():
            self._results[key] = _Stopped(key)
            return
        out = self._base / key.replace(' ', '_')
        try:
            self._results[key] = run_script(args, out, started=self._started,
                                            log=self._logs.append)
        except Exception as e:   # kept for the test that asks for this run
            self._results[key] = e
            return
        for mode in follow_ups:
            self._results.follow_ups[key, mode] = self._follow_up(_replay_args(out, mode))

    def _follow_up(self, args: list[str]):
        """One follow-up (its completed process, or the exception it raised)."""
        if self._stopping.is_set():
            return _Stopped(args)
        t0 = time.monotonic()
        popen = subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        self._started(popen)
        try:
            stdout, stderr = popen.communicate(timeout=600)
        except subprocess.TimeoutExpired as e:
            popen.kill()
            popen.communicate()
            return e
        self._logs.append(f'--- {" ".join(Path(a).name for a in args)}: '
                          f'{time.monotonic() - t0:.0f} s')
        return subprocess.CompletedProcess(popen.args, popen.returncode, stdout, stderr)

    def results(self) -> TaskRuns:
        """The runs (started if they were not): asking for one waits for it."""
        self.start()
        return self._results

    def _wait_for(self, key: str) -> None:
        """Until run ``key`` and its follow-ups are done (a key not run: at once); print the
        summaries of the runs done so far (once)."""
        if key in self._done:
            self._done[key].wait()
        while self._logs:
            print(self._logs.pop(0))

    def stop(self) -> None:
        if self._thread.ident is None:
            return
        self._stopping.set()
        if self._popen is not None and self._popen.poll() is None:
            self._popen.send_signal(signal.SIGINT)
        self._thread.join(timeout=120)
