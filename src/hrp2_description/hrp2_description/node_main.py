"""The ``main()`` every node executable of this project shares (ros2/demos jazzy style)."""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             threads: int = 1) -> None:
    """Init rclpy, spin the node built by ``factory`` until shutdown, clean up.

    Args:
        factory: builds the node (after ``rclpy.init``).
        args: command line (default ``sys.argv``).
        threads: executor threads; more than one lets service callbacks wait on topics.
    """
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    try:
        node = factory()
        if threads > 1:
            executor = MultiThreadedExecutor(num_threads=threads)
            executor.add_node(node)
            executor.spin()
        else:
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
