"""A subscription read without an executor: wait for it, take what came.

rclpy's executors rebuild a wait set from every entity of their nodes on each pass, in
Python: for the sim's one ``/joint_commands`` subscription that was a quarter of the sim's
CPU in a lockstep step-over (py-spy, 2026-12-18). Here the wait set holds that one
subscription and is waited on directly; no callback runs, the caller takes the messages.
:func:`take_all` takes them from any subscription no executor spins (one that is only
sampled, never waited on, needs no wait set of its own).
"""

from __future__ import annotations

from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.utilities import timeout_sec_to_nsec


def take_all(subscription) -> list:
    """Every message that came to ``subscription`` since the last take, oldest first (maybe
    none); serialized bytes for a raw subscription."""
    out = []
    with subscription.handle:
        while True:
            got = subscription.handle.take_message(subscription.msg_type, subscription.raw)
            if got is None:
                return out
            out.append(got[0])


class DirectSubscription:
    """One subscription of ``node``, waited on by itself.

    Without ``callback`` no executor may spin ``node`` (it would take the messages and drop
    them). With one, an executor may spin it now and then too: a message taken there goes
    to ``callback``, one taken here to the caller (the controller passes its handler and
    hands it what it takes, see ``RmcControllerNode.serve``).

    Args:
        node: owns the subscription.
        msg_type: message class.
        topic: topic name.
        qos: QoS profile or depth.
        raw: take serialized bytes instead of message objects.
        callback: what an executor spinning ``node`` calls with a message it takes.
    """

    def __init__(self, node: Node, msg_type, topic: str, qos, raw: bool = False,
                 callback=None) -> None:
        self.subscription = node.create_subscription(
            msg_type, topic, callback or (lambda _: None), qos, raw=raw)
        self._wake = GuardCondition(None, None, context=node.context)
        self._wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, node.context.handle)

    def wait(self, timeout_s: float) -> bool:
        """Block until a message is ready, :meth:`wake` is called or ``timeout_s`` passed;
        True when a message is ready."""
        handle = self.subscription.handle
        with handle, self._wake.handle:
            self._wait_set.clear_entities()
            self._wait_set.add_subscription(handle)
            self._wait_set.add_guard_condition(self._wake.handle)
            self._wait_set.wait(timeout_sec_to_nsec(max(0.0, timeout_s)))
            return handle.pointer in self._wait_set.get_ready_entities('subscription')

    def wake(self) -> None:
        """End a :meth:`wait` of another thread now (e.g. to stop it)."""
        self._wake.trigger()

    def take_all(self) -> list:
        """Every message that came since the last take, oldest first (maybe none)."""
        return take_all(self.subscription)
