"""Launch-free orchestration: start node executables as processes, wait for them, stop them.

A :class:`Graph` owns one ROS domain (a ``ROS_DOMAIN_ID`` leased through a lock file, so
two graphs on one machine or parallel tests never cross-talk; discovery is limited to
localhost), starts the very files ``ros2 run <pkg> <exe>`` starts (found on
AMENT_PREFIX_PATH under ``lib/<pkg>/<exe>``) with a parameter file, waits until each node's
services/topics are visible, and stops everything in reverse order: SIGINT, then SIGTERM,
then SIGKILL after grace periods, each sent to the node's own process group. Children die
with the orchestrating process even when it is killed with SIGKILL: each is started through
a two-line wrapper that sets ``PR_SET_PDEATHSIG`` and then execs the node (no
``preexec_fn`` in a process whose DDS threads already run), and always from one spawner
thread that lives as long as the process (the death signal follows the thread that forked,
so a node started from a short-lived thread would otherwise die with that thread). The
environment of each child is passed to it; this process's own is left as it was.
"""

from __future__ import annotations

import atexit
import dataclasses
import fcntl
import os
import queue
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable

import yaml

DOMAIN_RANGE = range(1, 101)  # Fast DDS ports stay valid for domain ids 0..101 (ROS docs)
LOCK_DIR = Path(tempfile.gettempdir()) / 'hrp2_ros_domains'
PR_SET_PDEATHSIG = 1  # linux/prctl.h


class NodeStartError(RuntimeError):
    """A node process exited or did not become ready in time."""


class ExecutableNotFound(FileNotFoundError):
    """No ``lib/<pkg>/<exe>`` on AMENT_PREFIX_PATH."""


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """What to start and how to know it is up.

    Attributes:
        package: ROS package name.
        executable: executable name, as for ``ros2 run``.
        name: label for logs and errors (default: the executable).
        parameters: ROS parameters, written to a parameter file.
        wait_for_services: service names that must be visible before it counts as up.
        wait_for_topics: topic names that must be visible before it counts as up.
        use_sim_time: override of the graph's default.
        ready_timeout_s: how long to wait for it to come up [s].
        command: run this argv instead of the package executable (test peers, tools).
    """

    package: str
    executable: str
    name: str = ''
    parameters: dict[str, Any] = dataclasses.field(default_factory=dict)
    wait_for_services: tuple[str, ...] = ()
    wait_for_topics: tuple[str, ...] = ()
    use_sim_time: bool | None = None
    ready_timeout_s: float = 60.0
    command: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """Name used in logs."""
        return self.name or self.executable


def find_executable(package: str, executable: str) -> Path:
    """Locate ``<prefix>/lib/<package>/<executable>`` on AMENT_PREFIX_PATH.

    Raises:
        ExecutableNotFound: listing the executables the package does have.
    """
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in prefixes:
        path = prefix / 'lib' / package / executable
        if path.is_file() and os.access(path, os.X_OK):
            return path
    available = sorted({p.name for prefix in prefixes
                        for p in (prefix / 'lib' / package).glob('*') if p.is_file()})
    raise ExecutableNotFound(
        f'no executable {executable!r} in package {package!r} on AMENT_PREFIX_PATH; '
        f'available: {available or "none (is the workspace built and env.sh sourced?)"}')


class DomainLease:
    """Exclusive use of one ROS_DOMAIN_ID on this machine, held by an flock."""

    def __init__(self, domain_id: int | None = None) -> None:
        LOCK_DIR.mkdir(parents=True, exist_ok=True)
        candidates = [domain_id] if domain_id is not None else random.sample(
            list(DOMAIN_RANGE), len(DOMAIN_RANGE))
        for candidate in candidates:
            handle = open(LOCK_DIR / f'{candidate}.lock', 'w')
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                continue
            self.domain_id, self._handle = candidate, handle
            return
        raise RuntimeError(f'no free ROS domain id in {candidates[:5]}... ({LOCK_DIR})')

    def release(self) -> None:
        """Give the domain back."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None


# run by the child's own interpreter before it becomes the node: SIGTERM when the parent
# dies, and exit at once if it already has (the parent pid is no longer the orchestrator)
DIE_WITH_PARENT = ('import ctypes, os, sys; '
                   f'ctypes.CDLL("libc.so.6", use_errno=True).prctl({PR_SET_PDEATHSIG}, '
                   f'{int(signal.SIGTERM)}); '
                   'os.getppid() == int(sys.argv[1]) or sys.exit(3); '
                   'os.execvp(sys.argv[2], sys.argv[2:])')


class _Spawner:
    """One daemon thread of this process that starts every child (see the module
    docstring): ``popen`` hands the call to it and waits for the result."""

    _lock = threading.Lock()
    _instance: '_Spawner | None' = None

    def __init__(self) -> None:
        self._jobs: queue.Queue = queue.Queue()
        threading.Thread(target=self._run, name='graph-spawner', daemon=True).start()

    @classmethod
    def get(cls) -> '_Spawner':
        with cls._lock:
            if cls._instance is None:
                cls._instance = cls()
            return cls._instance

    def _run(self) -> None:
        while True:
            args, kwargs, done = self._jobs.get()
            try:
                done.put((subprocess.Popen(args, **kwargs), None))
            except BaseException as exc:  # noqa: BLE001 - handed back to the caller
                done.put((None, exc))

    def popen(self, args: list[str], **kwargs: Any) -> subprocess.Popen:
        done: queue.Queue = queue.Queue(maxsize=1)
        self._jobs.put((args, kwargs, done))
        popen, exc = done.get()
        if exc is not None:
            raise exc
        return popen


@dataclasses.dataclass
class ManagedProcess:
    """A started node process."""

    spec: NodeSpec
    popen: subprocess.Popen
    log_path: Path

    def stderr_tail(self, lines: int = 30) -> str:
        """Last lines of the process's combined output."""
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])

    @property
    def alive(self) -> bool:
        """True while the process runs."""
        return self.popen.poll() is None


class SigintAtSafePoints:
    """Holds back SIGINT while rclpy runs, and delivers it to the handler it was meant for
    between two ``spin_once`` calls (``caught`` says when to stop spinning) or on exit.

    A KeyboardInterrupt raised inside rclpy can leave one of its objects half built: a
    ``Task`` interrupted in its constructor printed 'Exception ignored in: Future.__del__
    ... AttributeError' at Ctrl-C (seen once in CI). Only the main thread receives Python
    signal handlers; elsewhere this does nothing.
    """

    def __init__(self) -> None:
        self.caught = False
        self._previous = None

    def __enter__(self) -> 'SigintAtSafePoints':
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._hold)
        return self

    def _hold(self, signum, frame) -> None:
        self.caught = True

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            if self.caught:
                signal.raise_signal(signal.SIGINT)   # now, to the handler it was meant for


class GraphClient:
    """An rclpy node of this process on one ROS domain (localhost discovery): service calls
    and spinning for the scripts and the command-line client of a running graph.

    Args:
        domain_id: the graph's ``ROS_DOMAIN_ID``.
    """

    def __init__(self, domain_id: int) -> None:
        import rclpy  # imported here so that the module loads without a ROS environment
        self._rclpy = rclpy
        self.domain_id = domain_id
        self.context = rclpy.Context()
        # rcl reads the discovery range from the environment when the context starts; set it
        # for that moment only
        before = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        try:
            rclpy.init(context=self.context, domain_id=self.domain_id,
                       signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        finally:
            if before is None:
                del os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']
            else:
                os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = before
        self.node = rclpy.create_node(f'orchestrator_{os.getpid()}', context=self.context)
        from rclpy.executors import SingleThreadedExecutor
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        # subscriptions whose messages are taken in batches (collect): on a node of their
        # own that no executor spins
        self._collector = None
        self._collected: list = []
        self._taken_at = 0.0
        # one client per service for the life of this process: each new client is a new
        # reply reader that the server must discover before its first reply can reach it
        # (a fresh client per call lost that race now and then: an answer never came)
        self._clients: dict = {}

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        try:
            self.executor.shutdown()
            if self._collector is not None:
                self._collector.destroy_node()
            self.node.destroy_node()
            self._rclpy.try_shutdown(context=self.context)
        except Exception:  # noqa: BLE001 - shutting down anyway
            pass

    # -- use -----------------------------------------------------------------------------
    def call(self, srv_type: type, name: str, request: Any, timeout_s: float = 30.0,
             discovery_s: float | None = None) -> Any:
        """Call a service of the graph and return its response.

        Args:
            timeout_s: for the answer (and for finding the server, unless ``discovery_s``).
            discovery_s: how long to wait for the server to be visible.

        Raises:
            TimeoutError: no server or no answer in time.
        """
        client = self._clients.get((srv_type, name))
        if client is None:
            with SigintAtSafePoints():
                client = self.node.create_client(srv_type, name)
            self._clients[(srv_type, name)] = client
        wait = timeout_s if discovery_s is None else discovery_s
        if not client.wait_for_service(timeout_sec=wait):
            raise TimeoutError(f'service {name} not available within {wait} s')
        with SigintAtSafePoints():
            future = client.call_async(request)
        self.wait_future(future, timeout_s)
        if not future.done():
            client.remove_pending_request(future)
            raise TimeoutError(f'service {name} did not answer within {timeout_s} s')
        return future.result()

    def wait_future(self, future: Any, timeout_s: float) -> bool:
        """Spin until ``future`` is done; returns whether it is.

        Polls ``spin_once`` with a 1 ms timeout: rclpy's ``spin_until_future_complete`` took
        4x longer per service round trip here (2 ms vs 0.5 ms median).
        """
        return self.spin_until(future.done, timeout_s, period_s=0.001)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float,
                   period_s: float = 0.05) -> bool:
        """Process this process's callbacks until ``predicate()`` is true or time runs out.

        ``predicate`` is checked after every callback, and at least every ``period_s`` when
        none comes (each empty wait costs a wait set: at 10 ms it took 3.5 % of a core).
        The collected topics (:meth:`collect`) are taken before each check (at most every
        :attr:`TAKE_PERIOD_S`, and once more at the end).

        Returns:
            Whether the predicate became true.
        """
        deadline = time.monotonic() + timeout_s
        with SigintAtSafePoints() as sigint:
            while time.monotonic() < deadline and not sigint.caught:
                if time.monotonic() - self._taken_at >= self.TAKE_PERIOD_S:
                    self._take_collected()
                if predicate():
                    return True
                self.executor.spin_once(timeout_sec=period_s)
            self._take_collected()
        return predicate()

    COLLECT_DEPTH = 2000   # messages a collected topic keeps between takes (10 s at 200 Hz)
    TAKE_PERIOD_S = 0.01   # a service call spins every 1 ms: no take each time

    def collect(self, msg_type: type, topic: str,
                sink: list | Callable[[Any], None]) -> None:
        """Subscribe ``topic`` for this client's life: its messages go to ``sink`` (a list
        they are appended to, or a callable called with each), oldest first, whenever
        :meth:`spin_until` runs.

        For the per-tick topics a test or a script keeps: a callback per message costs an
        executor pass, and four 200 Hz topics took a test process 18 s of CPU in a 35 s
        pivot (py-spy, 2026-12-21). These are taken in batches from a node that no executor
        spins; each keeps up to :attr:`COLLECT_DEPTH` messages between two takes (reliable).
        Not for what must be answered at once (a lockstep command).
        """
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=self.COLLECT_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        with SigintAtSafePoints():
            if self._collector is None:
                self._collector = self._rclpy.create_node(
                    f'collector_{os.getpid()}', context=self.context,
                    start_parameter_services=False)
            subscription = self._collector.create_subscription(msg_type, topic,
                                                               lambda _: None, qos)
        if isinstance(sink, list):
            add = sink.extend
        else:
            def add(messages: list) -> None:
                for message in messages:
                    sink(message)
        self._collected.append((subscription, add))

    def _take_collected(self) -> None:
        """Hand what came on the collected topics to their sinks (inside spin_until's
        SigintAtSafePoints)."""
        if not self._collected:
            return
        from hrp2_description.direct_subscription import take_all
        self._taken_at = time.monotonic()
        for subscription, add in self._collected:
            taken = take_all(subscription)
            if taken:
                add(taken)

    def wait_for_message(self, msg_type: type, topic: str, timeout_s: float) -> bool:
        """Whether a message of ``topic`` arrives within ``timeout_s``; subscribed only for
        the wait (a 200 Hz topic costs nothing afterwards).

        A topic that is visible is not yet flowing: e.g. ``/wbc/state`` comes only once the
        controller is in the loop with the sim, which took 2.2 s after its ``/wbc/execute``
        was visible in a loaded CI run (a plan sent then is refused: no robot state yet).
        """
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        got: list = []
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        with SigintAtSafePoints():
            sub = self.node.create_subscription(msg_type, topic, got.append, qos)
        try:
            return self.spin_until(lambda: bool(got), timeout_s)
        finally:
            with SigintAtSafePoints():
                self.node.destroy_subscription(sub)


class Graph(GraphClient):
    """A set of node processes on a private ROS domain.

    Args:
        log_dir: where each node's output and parameter file go.
        use_sim_time: default ``use_sim_time`` of started nodes.
        domain_id: force a domain id (default: lease a free one).
    """

    def __init__(self, log_dir: str | Path, use_sim_time: bool = True,
                 domain_id: int | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.use_sim_time = use_sim_time
        self._lease = DomainLease(domain_id)
        super().__init__(self._lease.domain_id)
        # one BLAS/OpenMP thread per node unless the user says otherwise: five processes
        # share two cores in lockstep, and OpenBLAS's spinning worker threads (one per core
        # by default) take the cores the sim and the controller wait for
        threads = {name: os.environ.get(name, '1')
                   for name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS')}
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id),
                        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', **threads)
        self.processes: list[ManagedProcess] = []
        self.exit_codes: dict[str, int | None] = {}   # label -> exit code, once stopped
        self._stopped = False
        atexit.register(self.stop)

    # -- start -------------------------------------------------------------------------
    def start(self, spec: NodeSpec, wait: bool = True) -> ManagedProcess:
        """Start a node process and (by default) wait until it is up.

        Raises:
            ExecutableNotFound: the package has no such executable.
            NodeStartError: it exited or did not come up within ``spec.ready_timeout_s``.
        """
        argv = list(spec.command) or [str(find_executable(spec.package, spec.executable))]
        params = dict(spec.parameters)
        sim_time = self.use_sim_time if spec.use_sim_time is None else spec.use_sim_time
        params.setdefault('use_sim_time', sim_time)
        params_file = self.log_dir / f'{spec.label}.params.yaml'
        params_file.write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}))
        log_path = self.log_dir / f'{spec.label}.log'
        with open(log_path, 'wb') as log:
            popen = _Spawner.get().popen(
                [sys.executable, '-c', DIE_WITH_PARENT, str(os.getpid()), *argv,
                 '--ros-args', '--params-file', str(params_file)],
                env=self.env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                start_new_session=True)
        proc = ManagedProcess(spec, popen, log_path)
        self.processes.append(proc)
        if wait:
            self.wait_ready(proc)
        return proc

    def start_all(self, specs: list[NodeSpec]) -> list[ManagedProcess]:
        """Start several nodes at once, then wait until each is up: their start-ups (imports,
        model loading, discovery) overlap, so a four-node stack came up in 11 s instead of
        23 s one after the other here. Each node must cope with its peers coming up in any
        order (they do: clients wait for services, subscribers for messages).

        Raises:
            ExecutableNotFound: a package has no such executable (nothing is started).
            NodeStartError: a node exited or did not come up in time (the others stay up
                until :meth:`stop`).
        """
        for spec in specs:   # every executable found before anything starts
            if not spec.command:
                find_executable(spec.package, spec.executable)
        procs = [self.start(spec, wait=False) for spec in specs]
        for proc in procs:
            self.wait_ready(proc)
        return procs

    def wait_ready(self, proc: ManagedProcess) -> None:
        """Block until the process's services and topics are visible.

        Raises:
            NodeStartError: with the node's output tail.
        """
        spec = proc.spec
        deadline = time.monotonic() + spec.ready_timeout_s
        missing: list[str] = []
        while time.monotonic() < deadline:
            if not proc.alive:
                raise NodeStartError(
                    f'node {spec.label!r} ({spec.package}/{spec.executable}) exited with code '
                    f'{proc.popen.returncode} while starting; its output ({proc.log_path}):\n'
                    f'{proc.stderr_tail()}')
            services = {n for n, _ in self.node.get_service_names_and_types()}
            topics = {n for n, _ in self.node.get_topic_names_and_types()}
            missing = ([s for s in spec.wait_for_services if s not in services]
                       + [t for t in spec.wait_for_topics if t not in topics])
            if not missing:
                return
            time.sleep(0.05)
        raise NodeStartError(
            f'node {spec.label!r} did not become ready within {spec.ready_timeout_s:.0f} s '
            f'(still missing: {missing}); its output ({proc.log_path}):\n{proc.stderr_tail()}')

    # -- stop ------------------------------------------------------------------------------
    @staticmethod
    def _signal_and_wait(procs: list[ManagedProcess], sig: int, grace_s: float) -> None:
        for proc in procs:
            if proc.alive:
                try:
                    os.killpg(proc.popen.pid, sig)   # its own group (start_new_session)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        for proc in procs:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                proc.popen.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                pass

    def stop_process(self, proc: ManagedProcess, grace_int_s: float = 5.0,
                     grace_term_s: float = 3.0) -> int | None:
        """Stop one process: SIGINT, then SIGTERM, then SIGKILL (each escalation said on
        stderr: a recorder cut by SIGKILL leaves a bag without its summary). Returns its exit
        code, also kept in ``exit_codes``."""
        previous = None
        for sig, grace in ((signal.SIGINT, grace_int_s), (signal.SIGTERM, grace_term_s),
                           (signal.SIGKILL, 2.0)):
            if not proc.alive:
                break
            if previous is not None:
                print(f'graph: {proc.spec.label} still running {previous[1]:.0f} s after '
                      f'{signal.Signals(previous[0]).name}: sending {signal.Signals(sig).name}',
                      file=sys.stderr, flush=True)
            self._signal_and_wait([proc], sig, grace)
            previous = (sig, grace)
        self.exit_codes[proc.spec.label] = proc.popen.returncode
        return proc.popen.returncode

    def stop(self) -> None:
        """Stop every process, last started first, and release the domain. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        for proc in reversed(self.processes):
            self.stop_process(proc)
        self.close()
        self._lease.release()
        atexit.unregister(self.stop)

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
