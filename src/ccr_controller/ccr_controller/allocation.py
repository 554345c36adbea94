"""Tension allocation for the underactuated chain: least squares of P B u = tau_p, then clipping.

The law (eq. 43) asks for a generalized force tau_p in the n-dimensional range of P, but
only m = 3 tendon pairs act (tau = B u), so u is the least-squares solution of P B u = tau_p,
clipped to the tension bound. Saturation events count transitions into the bound, per tendon
(a tension that stays at the bound is one event; leaving and re-entering is another), summed over
the tendons: the "Sat." column of Table III.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True)
def count_transitions(saturated, previous, events):
    """Saturation events of one update: events[t] += 1 for each tendon t that is saturated now
    and was not at the previous update; previous becomes saturated (both updated in place).
    The one count of the stack: the allocator's, the compiled loops' (fused.py) and the
    metrics' over a recorded history (transitions_per_sample)."""
    for t in range(previous.shape[0]):
        if saturated[t] and not previous[t]:
            events[t] += 1
        previous[t] = saturated[t]


@njit(cache=True)
def transitions_per_sample(flags):
    """The saturation events of each sample of an (N, m) history of saturated flags, the
    history starting from unsaturated as the allocator does (count_transitions, row by row)."""
    n, m = flags.shape
    previous = np.zeros(m, dtype=np.bool_)
    events = np.zeros(m, dtype=np.int64)
    entered = np.zeros(n, dtype=np.int64)
    for k in range(n):
        before = events.sum()
        count_transitions(flags[k], previous, events)
        entered[k] = events.sum() - before
    return entered


@dataclass(frozen=True)
class Allocation:
    u_raw: np.ndarray  # least-squares tensions before clipping [N]
    u: np.ndarray  # clipped tensions [N]
    saturated: np.ndarray  # bool per tendon: |u_raw| >= bound


class TensionAllocator:
    """The bound and rcond of the law's allocation (kernel.allocate: u = argmin |P B u - tau_p|,
    clipped to [-bound, bound], inside kernel.law_end) and its saturation-event counter."""

    def __init__(self, n_tendons: int, bound: float = 20.0, rcond: float = 1e-10) -> None:
        if not np.isfinite(bound) or bound <= 0.0:
            raise ValueError(f"tension bound must be a positive finite number, got {bound}")
        self.m = int(n_tendons)
        self.bound = float(bound)
        self.rcond = float(rcond)
        self.reset()

    def reset(self) -> None:
        self.previous = np.zeros(self.m, dtype=bool)
        self.events_per_tendon = np.zeros(self.m, dtype=np.int64)

    @property
    def events(self) -> int:
        return int(self.events_per_tendon.sum())

    def record(self, u_raw: np.ndarray, u: np.ndarray, saturated: np.ndarray,
               counted: tuple[np.ndarray, np.ndarray] | None = None) -> Allocation:
        """The Allocation of tensions the law already clipped (kernel.law_end's u and
        saturated), so that no update path clips twice, with its saturation events counted:
        here (count_transitions), or added from ``counted`` = (events per tendon, saturated
        flags of the last update) when a compiled loop counted several updates itself."""
        if counted is None:
            count_transitions(saturated, self.previous, self.events_per_tendon)
        else:
            events, previous = counted
            self.events_per_tendon += events
            self.previous = previous.copy()
        return Allocation(u_raw, u, saturated)
