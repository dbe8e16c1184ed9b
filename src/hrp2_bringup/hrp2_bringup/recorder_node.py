"""Node ``recorder``: record every topic of the graph, raw, into one rosbag2 MCAP bag.

Topics are discovered every ``discovery_period_s`` (topics that appear later are picked up
too; a topic that has only subscribers so far is subscribed already, so that a publisher
appearing later loses no first message) and subscribed with ``raw=True``: the CDR bytes go
to the file untouched. The QoS of each subscription is chosen to match every publisher
(best effort if any publisher is best effort, transient local only if all are), with a deep
queue so that bursts are not dropped.

No executor: every ``drain_period_s`` the recorder takes whatever has arrived on every
subscription (an executor pass per message cost 80 % of the recorder's CPU, measured with
py-spy during a pivot run, and the recorder shares two cores with the lockstep graph). Each
message is logged at the time the middleware received it; its MCAP ``publish_time`` is the
publisher's source timestamp (what ``scripts/bench.py tick_profile`` reads). The node serves
no parameter services (nothing would answer them).
An action's hidden topics (``*/_action/feedback``, ``*/_action/status``) are not recorded,
as ``ros2 bag record`` leaves them out by default; ``/task/status`` carries the progress.
SIGINT or SIGTERM close the bag cleanly, after taking what still arrives for at most 2 s (at
once on a second signal); per-topic counts are printed at exit. The chunk in
progress is written out every ``FLUSH_PERIOD_S``, so that a recorder killed outright (SIGKILL,
a crash) leaves a bag readable up to at most that long before its end.
"""

from __future__ import annotations

import dataclasses
import importlib
import signal
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hrp2_bringup.message_definition import full_definition
from hrp2_description.node_main import answered_help, construct
from hrp2_description.parameters import Param, declare
from hrp2_bringup.ros2_bag_writer import QosProfile, Ros2BagWriter

FLUSH_PERIOD_S = 1.0    # wall time between writes of the chunk in progress (+0.1–0.2 % of
                        # bag size, measured on a step-over and a pivot bag)

@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """Recorder parameters."""

    output_dir: str             # bag directory to create
    discovery_period_s: float   # how often to look for new topics [s]
    drain_period_s: float       # how often to take what has arrived [s]
    queue_depth: int            # subscription queue depth [messages]
    exclude: tuple[str, ...]    # topic names not to record


# an action's feedback and status topics (``/pivot/_action/feedback``): hidden topics, which
# ``ros2 bag record`` also leaves out unless told (``--include-hidden-topics``); their
# ``pkg/action/Name_FeedbackMessage`` types are not ``pkg.action`` attributes
HIDDEN_ACTION_TOPIC = '/_action/'


def message_class(type_name: str) -> type:
    """Import the Python class of ``pkg/msg/Name``."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


PARAMETERS = (
    Param('output_dir', 'bag', 'bag directory to create (must not hold a bag already)'),
    Param('discovery_period_s', 0.1, 'how often to look for new topics', 's', 0.01, 10.0),
    Param('drain_period_s', 0.01, 'how often to take what has arrived', 's', 0.001, 1.0),
    Param('queue_depth', 5000, 'subscription queue depth', 'messages', 10, 1000000),
    Param('exclude', [''], 'topic names not to record'),
)


class Recorder(Node):
    """Raw subscriptions to every topic, written to a :class:`Ros2BagWriter`."""

    def __init__(self) -> None:
        super().__init__('recorder', start_parameter_services=False)
        v = declare(self, PARAMETERS)
        self.config = RecorderConfig(**{**v, 'exclude': tuple(e for e in v['exclude'] if e)})
        self.writer = Ros2BagWriter(Path(self.config.output_dir))
        # topic -> (its subscription, what writes one message of it); None: not recordable
        self._recorded: dict[str, tuple | None] = {}
        self._registered: set[str] = set()     # topics with a channel in the bag
        self._early: set[str] = set()          # subscribed before any publisher was seen
        self.discover()
        self.get_logger().info(f'recording to {self.writer.mcap_path}')

    def _qos_for(self, topic: str) -> tuple[QoSProfile, list[QosProfile], str]:
        infos = self.get_publishers_info_by_topic(topic)
        offered = [QosProfile(
            reliability=('best_effort' if i.qos_profile.reliability
                         == ReliabilityPolicy.BEST_EFFORT else 'reliable'),
            durability=('transient_local' if i.qos_profile.durability
                        == DurabilityPolicy.TRANSIENT_LOCAL else 'volatile'),
            depth=i.qos_profile.depth) for i in infos]
        best_effort = any(q.reliability == 'best_effort' for q in offered)
        latched = bool(offered) and all(q.durability == 'transient_local' for q in offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.config.queue_depth,
            reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))
        type_hash = str(getattr(infos[0], 'topic_type_hash', '')) if infos else ''
        if not type_hash.startswith('RIHS'):
            type_hash = ''
        return qos, offered, type_hash

    def discover(self) -> None:
        """Subscribe to topics not yet recorded.

        A topic that so far has only subscribers (``/joint_commands`` while the sim waits for
        its controller) is subscribed with their reliability already, so that the first
        messages of a publisher that appears later are not lost to discovery; it enters the
        bag with its publishers' QoS at its first message.
        """
        self._resubscribe_latched()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self.config.exclude:
                continue
            if HIDDEN_ACTION_TOPIC in topic:
                self._recorded[topic] = None
                self.get_logger().info(f'not recording {topic}: an action\'s hidden topic '
                                       f'(the task\'s progress is on /task/status)')
                continue
            type_name = types[0]
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                qos = self._qos_for(topic)[0]
            else:
                others = [i for i in self.get_subscriptions_info_by_topic(topic)
                          if i.node_name != self.get_name()]
                if not others:
                    continue
                reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                               for i in others)
                qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.config.queue_depth,
                                 reliability=(ReliabilityPolicy.RELIABLE if reliable
                                              else ReliabilityPolicy.BEST_EFFORT),
                                 durability=DurabilityPolicy.VOLATILE)
                self._early.add(topic)
            try:
                cls = message_class(type_name)
                full_definition(type_name)
            except (ImportError, AttributeError, LookupError, ValueError) as exc:
                self.get_logger().error(f'cannot record {topic} [{type_name}]: {exc}')
                self._recorded[topic] = None
                continue
            if publishers:
                self._register(topic, type_name)
            subscription = self.create_subscription(
                cls, topic, lambda _: None, qos, raw=True)   # taken by drain(), no executor
            self._recorded[topic] = (subscription, self._writer_for(topic, type_name))
            self.get_logger().debug(f'recording {topic} [{type_name}]')

    def _resubscribe_latched(self) -> None:
        """A topic subscribed early whose publishers turn out latched (transient local) is
        subscribed again with their QoS, unless a message came already: the early, volatile
        subscription misses a latched message published before it matched. (The planner's
        subscription to ``/scene/obstacle`` showed up before the sim's publisher once, and
        that bag had no obstacle, so no measured clearance.) The new subscription gets the
        latched message from the publisher's history, so nothing is lost or doubled."""
        for topic in list(self._early):
            if not self.get_publishers_info_by_topic(topic):
                continue
            self._early.discard(topic)
            qos = self._qos_for(topic)[0]
            if topic in self._registered or qos.durability != DurabilityPolicy.TRANSIENT_LOCAL:
                continue
            subscription, write = self._recorded[topic]
            self.destroy_subscription(subscription)
            self._recorded[topic] = (self.create_subscription(
                subscription.msg_type, topic, lambda _: None, qos, raw=True), write)
            self.get_logger().debug(f'{topic}: subscribed again, latched')

    def _register(self, topic: str, type_name: str) -> None:
        """The topic's channel in the bag, with the QoS its publishers offer now."""
        _, offered, type_hash = self._qos_for(topic)
        self.writer.add_topic(topic, type_name, full_definition(type_name), offered, type_hash)
        self._registered.add(topic)

    def _writer_for(self, topic: str, type_name: str):
        writer = self.writer

        def write(data: bytes, received_ns: int, sent_ns: int) -> None:
            if topic not in self._registered:
                self._register(topic, type_name)
            writer.write(topic, data, received_ns, sent_ns)
        return write

    def drain(self) -> int:
        """Write every message that has arrived on any subscription; how many."""
        taken = 0
        for entry in list(self._recorded.values()):
            if entry is None:
                continue
            subscription, write = entry
            with subscription.handle:
                while True:
                    got = subscription.handle.take_message(subscription.msg_type, True)
                    if got is None:
                        break
                    data, info = got
                    received = int(info.get('received_timestamp') or time.time_ns())
                    write(data, received, int(info.get('source_timestamp') or received))
                    taken += 1
        return taken

    def close(self) -> None:
        """Close the bag and print what it holds."""
        path = self.writer.close()
        counts = self.writer.topics
        lines = [f'  {n:40s} {c:8d}' for n, c in sorted(counts.items())]
        print(f'recorder: wrote {sum(counts.values())} messages on {len(counts)} topics '
              f'to {path}', *lines, sep='\n', flush=True)


def spin_until_signal(node: Recorder, drain_quiet_s: float = 0.3,
                      drain_limit_s: float = 2.0) -> None:
    """Drain and discover until SIGINT/SIGTERM, then take what is still arriving until the
    graph has been quiet for ``drain_quiet_s``, for at most ``drain_limit_s`` (a publisher
    that goes on does not keep the bag open) and not after a second signal (the graph's
    SIGTERM after its SIGINT: the bag is closed at once, before a SIGKILL would cut it).

    rclpy's own handlers would shut the context down at once and drop the messages that
    arrived but were not taken yet; ours only count the signals. They take no lock: Python
    runs a handler in the main thread between two bytecodes, and one that sets a
    ``threading.Event`` the loop waits on deadlocks when the signal comes while
    ``Event.wait`` holds the event's lock (the wait and the handlers then wait for each
    other; the likely cause of the two runs, 2026-12-21 and -25, whose recorder never
    closed its bag and was killed).
    """
    signals: list[int] = []

    def on_signal(number, _frame) -> None:
        signals.append(number)        # list.append takes no Python-level lock
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    period = node.config.drain_period_s
    next_discovery = time.monotonic() + node.config.discovery_period_s
    next_flush = time.monotonic() + FLUSH_PERIOD_S
    while not signals and rclpy.ok():
        node.drain()
        now = time.monotonic()
        if now >= next_discovery:
            node.discover()
            next_discovery = now + node.config.discovery_period_s
        if now >= next_flush:
            node.writer.flush()
            next_flush = now + FLUSH_PERIOD_S
        time.sleep(period)   # a signal is seen within one period
    stopped = quiet_since = time.monotonic()
    while (time.monotonic() - quiet_since < drain_quiet_s
           and time.monotonic() - stopped < drain_limit_s and len(signals) < 2
           and rclpy.ok()):
        if node.drain():
            quiet_since = time.monotonic()
        time.sleep(0.01)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run hrp2_bringup recorder``."""
    argv = sys.argv if args is None else args
    if answered_help(__doc__, argv, PARAMETERS):
        return
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = construct(Recorder, argv)
        spin_until_signal(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main(sys.argv)
