"""A bag's DDS publish times against the sim time its /clock messages carried, and which clock
its stamps are on. No ROS here.

``ticks`` are a bag's /clock messages as (publish time [ns], sim time [s]), in publish order.
A simulated graph stamps on sim time or, with the sim's ``stamp_clock: system``, on the system
clock, the clock of the publish times; the stamps tell which by lying nearer one or the other.
"""

from __future__ import annotations

import numpy as np


def sim_at(ticks: list[tuple[int, float]], published: np.ndarray) -> np.ndarray:
    """The sim time /clock had at the publish times [ns], linearly between its messages."""
    clock_ns = np.array([ns for ns, _ in ticks], dtype=np.int64)
    clock_sim = np.array([t for _, t in ticks])
    # times from the first tick: seconds since the epoch lose the microseconds
    return np.interp(1e-9 * (published - clock_ns[0]), 1e-9 * (clock_ns - clock_ns[0]),
                     clock_sim)


def stamps_on_system_clock(ticks: list[tuple[int, float]], published: np.ndarray,
                           stamps: np.ndarray) -> bool:
    """True when the stamps [s] lie nearer their messages' publish times [ns] than the sim time
    /clock had then (median over the messages; ticks and messages not empty)."""
    to_system = np.abs(1e-9 * published - stamps)
    to_sim = np.abs(sim_at(ticks, published) - stamps)
    return bool(np.median(to_system) < np.median(to_sim))


def sim_lag_ms(ticks: list[tuple[int, float]], published: np.ndarray,
               stamps: np.ndarray) -> np.ndarray:
    """Each message's publish time placed on /clock's sim time minus its stamp [s], in ms, for
    the messages published between the first and the last /clock message (outside them the
    sim time is not known); empty with fewer than two /clock messages."""
    if len(ticks) < 2:
        return np.zeros(0)
    inside = (ticks[0][0] <= published) & (published <= ticks[-1][0])
    return 1e3 * (sim_at(ticks, published[inside]) - stamps[inside])
