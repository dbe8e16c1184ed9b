"""Waiting in simulated time, so that a test does not depend on the machine's speed.

A window of "nothing moved" measured in wall seconds covers less of the robot's motion on a
slower machine; one measured on the sim's own stamps covers the same motion everywhere.
"""


def stamp_s(msg) -> float:
    """The header stamp of ``msg`` in seconds (the sim stamps its messages in sim time)."""
    s = msg.header.stamp
    return s.sec + s.nanosec * 1e-9


def spin_sim_seconds(graph, messages: list, seconds: float, timeout_s: float = 120.0) -> bool:
    """Spin ``graph`` until the newest of ``messages`` (a list a subscription appends the
    sim's stamped messages to) is ``seconds`` of sim time newer than the newest one now.

    Returns:
        Whether that much sim time passed before ``timeout_s`` wall seconds.
    """
    if not graph.spin_until(lambda: bool(messages), timeout_s):
        return False
    start = stamp_s(messages[-1])
    return graph.spin_until(lambda: stamp_s(messages[-1]) >= start + seconds, timeout_s)
