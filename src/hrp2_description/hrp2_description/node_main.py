"""The ``main()`` every node executable of this project shares (ros2/demos jazzy style)."""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> None:
    """Init rclpy, spin the node built by ``factory`` until shutdown, clean up.

    Args:
        factory: builds the node (after ``rclpy.init``).
        args: command line (default ``sys.argv``).
    """
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    try:
        node = factory()
        # single-threaded on purpose: rclpy's MultiThreadedExecutor added ~0.2 s of latency
        # per message here and broke the 5 ms lockstep
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
