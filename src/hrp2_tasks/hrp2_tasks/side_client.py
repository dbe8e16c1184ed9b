"""Service calls and one-off reads made from inside a task node's callbacks (rclpy).

A task node runs a single-threaded executor, which is busy while it runs a service
callback; calls made there go through a private helper node with its own executor. The only
module of this package that needs rclpy (imported when a node creates one).
"""

from __future__ import annotations

import time


class SideClientError(RuntimeError):
    """A service was not there or did not answer in time."""


class SideClient:
    """A private node and executor for calls and reads inside callbacks.

    Args:
        name: node name of the helper (e.g. ``pivot_manager_client``).
    """

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def client(self, srv_type, name: str):
        """A service client on the helper node."""
        return self.node.create_client(srv_type, name)

    def call(self, client, request, timeout_s: float):
        """Call and wait for the answer.

        Raises:
            SideClientError: the service is missing or did not answer in ``timeout_s``.
        """
        if not client.wait_for_service(timeout_sec=min(timeout_s, 5.0)):
            raise SideClientError(f'service {client.srv_name} is not available')
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        if not future.done() or future.result() is None:
            raise SideClientError(f'service {client.srv_name} did not answer in '
                                  f'{timeout_s:.0f} s')
        return future.result()

    def latest(self, topics: dict, timeout_s: float = 2.0) -> dict:
        """One fresh message of each topic ({key: (type, topic)}); missing keys are absent.

        Subscribes only for the read: high-rate topics cost nothing the rest of the time.
        """
        got: dict = {}
        subs = [self.node.create_subscription(
            cls, topic, lambda msg, key=key: got.__setitem__(key, msg), 10)
            for key, (cls, topic) in topics.items()]
        deadline = time.monotonic() + timeout_s
        try:
            while len(got) < len(topics) and time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.05)
        finally:
            for sub in subs:
                self.node.destroy_subscription(sub)
        return got
