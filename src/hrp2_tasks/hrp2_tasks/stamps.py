"""Time stamps: builtin_interfaces/Time <-> seconds, in one place."""

from __future__ import annotations

import math


def stamp_to_seconds(stamp) -> float:
    """Seconds of a builtin_interfaces/Time (or anything with sec and nanosec)."""
    return stamp.sec + 1e-9 * stamp.nanosec


def header_seconds(msg) -> float:
    """Seconds of a message's header stamp."""
    return stamp_to_seconds(msg.header.stamp)


def seconds_to_sec_nanosec(t: float) -> tuple[int, int]:
    """(sec, nanosec) of ``t`` seconds, rounded to the nanosecond (no message object: the
    sim's per-tick stamps)."""
    sec = math.floor(t + 1e-9)
    return sec, round((t - sec) * 1e9) % 1_000_000_000


def seconds_to_stamp(t: float):
    """builtin_interfaces/Time of ``t`` seconds (rounded to the nanosecond)."""
    from builtin_interfaces.msg import Time
    sec, nanosec = seconds_to_sec_nanosec(t)
    return Time(sec=sec, nanosec=nanosec)
