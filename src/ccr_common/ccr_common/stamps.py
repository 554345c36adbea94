"""Conversions between ROS time stamps (builtin_interfaces/Time) and seconds or nanoseconds,
the one place that writes them.

A stamp is any object with integer ``sec`` and ``nanosec`` fields (a message's header stamp,
or a stored copy of one), so callers without ROS types at hand (bag readers) use them too.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

NS_PER_S = 1_000_000_000


class StampLike(Protocol):
    sec: int
    nanosec: int


def to_ns(stamp: StampLike) -> int:
    """Nanoseconds of a stamp."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def to_seconds(stamp: StampLike) -> float:
    """Seconds of a stamp (float: about 0.2 us resolution at today's epoch times)."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def set_ns(stamp: Any, ns: int) -> Any:
    """Write ``ns`` nanoseconds into a stamp (sec floored, so negative times stay ordered);
    returns the stamp."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    stamp.sec, stamp.nanosec = sec, nanosec
    return stamp


def set_seconds(stamp: Any, t: float) -> Any:
    """Write ``t`` seconds into a stamp, rounded to the nanosecond; returns the stamp."""
    return set_ns(stamp, seconds_to_ns(t))


def seconds_to_ns(t: float) -> int:
    """Nanoseconds of ``t`` seconds, rounded; ValueError for a non-finite time."""
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {t}")
    sec = math.floor(t)
    return int(sec) * NS_PER_S + round((t - sec) * NS_PER_S)


def from_ns(ns: int) -> Any:
    """A new builtin_interfaces/Time of ``ns`` nanoseconds."""
    from builtin_interfaces.msg import Time

    return set_ns(Time(), ns)


def from_seconds(t: float) -> Any:
    """A new builtin_interfaces/Time of ``t`` seconds."""
    return from_ns(seconds_to_ns(t))
