"""Service calls and reads of a task node that its own executor does not handle (rclpy).

A task node runs a single-threaded executor, which is busy while it runs a service
callback; calls made there go through a private helper node with its own executor
(:class:`SideClient`). The per-tick topics a task node only samples are read from a node
that no executor spins (:class:`SampledTopics`, and :class:`TaskSamples` for ``/wbc/state``
and ``/clock``, which feed a task's progress and watchdog). The only module of this package
that needs rclpy (imported when a node creates one).
"""

from __future__ import annotations

import time


class SideClientError(RuntimeError):
    """A service was not there or did not answer in time."""


PROBE_WAIT_S = 1.0      # how long one connection probe waits for its answer [s]


def execute_probe():
    """The probe of ``/wbc/execute``: an empty plan with the reserved task id, which the
    controller refuses at once without a log line."""
    from hrp2_interfaces.msg import WholeBodyPlan
    from hrp2_interfaces.srv import ExecutePlan

    from hrp2_tasks.plan import PROBE_TASK_ID
    return ExecutePlan.Request(plan=WholeBodyPlan(task_id=PROBE_TASK_ID))


class SideClient:
    """A private node and executor for calls and reads inside callbacks.

    Before a client's first real request, one *probe* (a request the server answers without
    acting on it) must come back: a server can see a new client's request before its reply
    writer has matched the client's reply reader, and then the reply is lost (seen here: a
    /wbc/execute that a freshly started planner sent was never answered, while the
    controller had been up for seconds). A lost probe costs nothing and is sent again.

    Args:
        name: node name of the helper (e.g. ``pivot_manager_client``).
    """

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from hrp2_description.node_main import NO_SIM_TIME
        self.node = rclpy.create_node(name, parameter_overrides=NO_SIM_TIME)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._probes: dict = {}      # client -> its probe request
        self._connected: set = set()  # clients whose probe came back (since the last time-out)

    def client(self, srv_type, name: str, probe):
        """A service client on the helper node.

        Args:
            probe: a request of ``srv_type`` that the server answers without side effects.
        """
        client = self.node.create_client(srv_type, name)
        self._probes[client] = probe
        return client

    def call(self, client, request, timeout_s: float):
        """Call and wait for the answer.

        Raises:
            SideClientError: the service is missing or did not answer in ``timeout_s``.
        """
        deadline = time.monotonic() + timeout_s
        if not client.wait_for_service(timeout_sec=min(timeout_s, 5.0)):
            raise SideClientError(f'service {client.srv_name} is not available')
        if client not in self._connected:
            self._connect(client, deadline)
        future = client.call_async(request)
        self.executor.spin_until_future_complete(
            future, timeout_sec=max(0.0, deadline - time.monotonic()))
        if not future.done() or future.result() is None:
            client.remove_pending_request(future)
            self._connected.discard(client)     # a restarted server: probe it again first
            raise SideClientError(f'service {client.srv_name} did not answer in '
                                  f'{timeout_s:.0f} s')
        return future.result()

    def _connect(self, client, deadline: float) -> None:
        """Send the client's probe until one answer comes back (see the class docstring)."""
        while True:
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise SideClientError(f'service {client.srv_name} did not answer (a '
                                      'connection probe was never answered)')
            future = client.call_async(self._probes[client])
            self.executor.spin_until_future_complete(future, timeout_sec=min(PROBE_WAIT_S,
                                                                             left))
            if future.done() and future.result() is not None:
                self._connected.add(client)
                return
            client.remove_pending_request(future)

    def latest(self, topics: dict, timeout_s: float = 2.0) -> dict:
        """One fresh message of each topic ({key: (type, topic)}); missing keys are absent.

        Subscribes only for the read: high-rate topics cost nothing the rest of the time.
        """
        return self._collect(topics, lambda got, key, msg: got.__setitem__(key, msg), 10,
                             timeout_s)

    def at_stamp(self, topics: dict, stamp_s: float, timeout_s: float = 10.0) -> dict:
        """The message of each topic ({key: (type, topic)}) whose header stamp is the first
        at or after ``stamp_s`` (simulated time: the sim stamps every tick's messages with
        the tick's time, so a stamp still to come gives the same message in every run);
        keys that none came for within ``timeout_s`` of wall time are absent."""
        from hrp2_tasks.stamps import header_seconds

        def keep(got, key, msg):
            if key not in got and header_seconds(msg) >= stamp_s - 1e-6:
                got[key] = msg
        return self._collect(topics, keep, 50, timeout_s)

    def _collect(self, topics: dict, on_message, depth: int, timeout_s: float) -> dict:
        """Subscribe to ``topics`` for this read only, spin until ``on_message(got, key,
        msg)`` has filled ``got`` with every key or ``timeout_s`` passed; ``got``."""
        got: dict = {}
        subs = [self.node.create_subscription(
            cls, topic, lambda msg, key=key: on_message(got, key, msg), depth)
            for key, (cls, topic) in topics.items()]
        deadline = time.monotonic() + timeout_s
        try:
            while len(got) < len(topics) and time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.05)
        finally:
            for sub in subs:
                self.node.destroy_subscription(sub)
        return got


class SampledTopics:
    """Per-tick topics (200 Hz) that a task node only samples, read without its executor.

    They are subscribed raw, best effort, one deep, on a node of their own that no executor
    spins; :meth:`latest` takes what arrived. As subscriptions of the task node itself,
    ``/wbc/state`` and ``/clock`` woke its executor 400 times a second, in a process that
    shares two cores with the lockstep graph: sampled, the paper step-over went from
    0.55–0.57 to 0.49–0.50 wall seconds per simulated second (three runs each, measured).

    Args:
        name: node name of the helper (e.g. ``pivot_manager_sampled``).
        topics: key -> (message class, topic name).
    """

    def __init__(self, name: str, topics: dict[str, tuple[type, str]]) -> None:
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from hrp2_description.node_main import NO_SIM_TIME
        self.node = Node(name, start_parameter_services=False, parameter_overrides=NO_SIM_TIME)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._subscriptions = {
            key: self.node.create_subscription(cls, topic, lambda _: None, qos, raw=True)
            for key, (cls, topic) in topics.items()}

    def latest(self, key: str) -> bytes | None:
        """The newest message of that topic since the last call (serialized), None if none
        came."""
        from hrp2_description.direct_subscription import take_all
        taken = take_all(self._subscriptions[key])
        return taken[-1] if taken else None


class TaskSamples:
    """``/wbc/state`` and ``/clock`` of a task node, sampled every :attr:`PERIOD_S` on a
    timer of that node: they come at 200 Hz and carry the running task's progress and its
    watchdog (a :class:`~hrp2_tasks.task_tracker.TaskTracker`). The task node runs without
    ``use_sim_time`` (it would subscribe ``/clock`` on the node itself); :meth:`sim_time` is
    the simulated time it stamps its messages with.

    Args:
        owner: the task node (its executor runs the timer).
        name: node name of the helper (e.g. ``pivot_manager_sampled``).
        tracker: the task node's tracker, told what was heard.
        on_state: called with the newest controller state while a task runs.
        on_failed: called with the FAILED status of a task whose controller or sim went
            silent (after it is logged as an error).
    """

    PERIOD_S = 0.05       # 20 Hz of wall time

    def __init__(self, owner, name: str, tracker, on_state, on_failed) -> None:
        from hrp2_interfaces.msg import WbcState
        from rclpy.clock import Clock as WallClock, ClockType
        from rosgraph_msgs.msg import Clock
        self.topics = SampledTopics(name, {'wbc': (WbcState, '/wbc/state'),
                                           'clock': (Clock, '/clock')})
        self._owner, self._tracker = owner, tracker
        self._on_state, self._on_failed = on_state, on_failed
        self._sim_time = 0.0
        owner.create_timer(self.PERIOD_S, self._sample,
                           clock=WallClock(clock_type=ClockType.STEADY_TIME))

    def _sample(self) -> None:
        """What was heard since the last period: the newest state while a task runs, and a
        failure when the controller or the sim went silent."""
        now = time.monotonic()
        self._read_clock(now)
        state = self.newest_state(now) if self._tracker.running else None
        silent = self._tracker.check_silence(now)
        if state is not None:
            self._on_state(state)
        if silent is not None:
            self._owner.get_logger().error(silent.message)
            self._on_failed(silent)

    def sim_time(self) -> float:
        """The newest simulated time on ``/clock`` [s] (0 before the first), read now: what
        ``get_clock().now()`` gives a node with ``use_sim_time``."""
        self._read_clock(time.monotonic())
        return self._sim_time

    def _read_clock(self, wall_s: float) -> None:
        from rclpy.serialization import deserialize_message
        from rosgraph_msgs.msg import Clock

        from hrp2_tasks.stamps import stamp_to_seconds
        raw = self.topics.latest('clock')
        if raw is not None:
            self._sim_time = stamp_to_seconds(deserialize_message(raw, Clock).clock)
            self._tracker.heard_sim(wall_s, self._sim_time)

    def newest_state(self, wall_s: float):
        """The newest controller state since the last read (None if none came), told to
        the tracker as heard."""
        from hrp2_interfaces.msg import WbcState
        from rclpy.serialization import deserialize_message
        raw = self.topics.latest('wbc')
        if raw is None:
            return None
        self._tracker.heard(wall_s)
        return deserialize_message(raw, WbcState)
