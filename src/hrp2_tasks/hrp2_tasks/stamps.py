"""Time stamps: builtin_interfaces/Time <-> seconds, in one place."""

from __future__ import annotations


def stamp_to_seconds(stamp) -> float:
    """Seconds of a builtin_interfaces/Time (or anything with sec and nanosec)."""
    return stamp.sec + 1e-9 * stamp.nanosec


def header_seconds(msg) -> float:
    """Seconds of a message's header stamp."""
    return stamp_to_seconds(msg.header.stamp)


def seconds_to_stamp(t: float):
    """builtin_interfaces/Time of ``t`` seconds (rounded to the nanosecond)."""
    import math

    from builtin_interfaces.msg import Time
    sec = int(math.floor(t + 1e-9))
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)
