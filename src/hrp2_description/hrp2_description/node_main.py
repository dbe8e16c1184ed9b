"""The ``main()`` every node executable of this project shares (ros2/demos jazzy style)."""

from __future__ import annotations

import inspect
import os
import signal
import sys
import threading
import traceback
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hrp2_description.parameters import ParameterError, help_text


def answered_help(doc: str, argv: list[str], parameters: tuple = ()) -> bool:
    """Print the node's description and its parameter table (``parameters``: the node
    module's ``PARAMETERS``) for ``-h``/``--help`` (before any ``--ros-args``).

    Returns:
        True when help was asked for: the caller exits without starting the node (it would
        publish, record or move things).
    """
    ours = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '-h' not in ours and '--help' not in ours:
        return False
    try:
        print((doc or '').strip())
        print('\n' + help_text(parameters), flush=True)
    except BrokenPipeError:          # `--help | head`: the reader stopped early, not an error
        sys.stdout = open(os.devnull, 'w')
    return True


# ``parameter_overrides`` of a node that must not follow ``/clock`` whatever its parameters
# say: with ``use_sim_time`` rclpy subscribes ``/clock`` (200 Hz) on the node and every message
# wakes its executor. In the sim (the clock's source) that took 18 % of a core and in the
# step-over planner 13 %, on two cores that the lockstep graph is short of.
NO_SIM_TIME = [Parameter('use_sim_time', Parameter.Type.BOOL, False)]

REFUSAL_FLAGS = ('accepted', 'success', 'feasible')   # response fields set False on an error


def service_guard(logger: Any, name: str, callback: Callable) -> Callable:
    """``callback`` for ``create_service`` that cannot end the node: an exception inside it
    becomes a refusal (``accepted``/``success``/``feasible`` false, the error in
    ``message``), logged with its traceback. The node keeps serving. A coroutine callback
    (``async def``, run by the executor as a task) is guarded the same way."""
    def refuse(response, exc: Exception):
        logger.error(f'{name}: {type(exc).__name__}: {exc}\n{traceback.format_exc()}')
        for flag in REFUSAL_FLAGS:
            if hasattr(response, flag):
                setattr(response, flag, False)
        if hasattr(response, 'message'):
            response.message = (f'refused: {name} could not handle the request '
                                f'({type(exc).__name__}: {exc})')
        return response

    if inspect.iscoroutinefunction(callback):
        async def guarded_async(request, response):
            try:
                return await callback(request, response)
            except Exception as exc:  # noqa: BLE001 - no request may end the node
                return refuse(response, exc)
        return guarded_async

    def guarded(request, response):
        try:
            return callback(request, response)
        except Exception as exc:  # noqa: BLE001 - no request may end the node
            return refuse(response, exc)
    return guarded


def construct(factory: Callable[[], Node], argv: list[str]) -> Node:
    """``factory()``; a parameter the node cannot use ends the program with one line naming
    the valid values and exit status 2 (as a bad command-line flag), not a traceback."""
    try:
        return factory()
    except ParameterError as exc:
        print(f"{os.path.basename(argv[0]) if argv else 'node'}: {exc}", file=sys.stderr,
              flush=True)
        raise SystemExit(2) from None


def init_without_keyboard_interrupt(argv: list[str]) -> None:
    """``rclpy.init`` whose SIGINT ends ``spin`` without a KeyboardInterrupt.

    rclpy's handler shuts the context down (``spin`` then raises ExternalShutdownException
    between two callbacks) and then calls the handler that was there before it: Python's
    default raised KeyboardInterrupt at whatever bytecode the main thread was running, and
    once it hit a ``Task`` in its constructor ('Exception ignored in: Future.__del__ ...
    AttributeError' in a controller's log at the graph's stop, CI of 2026-12-24). A handler
    that does nothing takes that place before rclpy installs its own.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, lambda signum, frame: None)
    rclpy.init(args=argv)


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> None:
    """Init rclpy, spin the node built by ``factory`` until shutdown, clean up. A node with a
    ``serve(executor)`` method runs that loop instead, with a single-threaded executor that
    holds the node.

    Args:
        factory: builds the node (after ``rclpy.init``).
        args: command line (default ``sys.argv``).
    """
    argv = sys.argv if args is None else args
    module = sys.modules.get(getattr(factory, '__module__', ''), None)
    if answered_help(module.__doc__ if module else '', argv,
                     getattr(module, 'PARAMETERS', ())):
        return
    init_without_keyboard_interrupt(argv)
    node = None
    try:
        node = construct(factory, argv)
        # single-threaded on purpose: rclpy's MultiThreadedExecutor added ~0.2 s of latency
        # per message here and broke the 5 ms lockstep
        serve = getattr(node, 'serve', None)
        if callable(serve):     # a node with a loop of its own (the controller)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            try:
                serve(executor)
            finally:
                executor.remove_node(node)
        else:
            rclpy.spin(node)
    except ExternalShutdownException:   # SIGINT/SIGTERM: no KeyboardInterrupt (see above)
        pass
    except Exception:
        # SIGINT/SIGTERM shut the context down under a running callback (a publish then
        # raises 'context is invalid'): that is the shutdown asked for, not an error
        if node is None or node.context.ok():
            raise
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
