"""Which outputs of the simulator fall due at which plant step.

An output of rate f is due at the first step at or after each sample instant j / f
(j = 0, 1, ...), stamped with that step's exact time; when 1 / (f dt) is an integer the samples
are exactly periodic. No ROS here.
"""

from __future__ import annotations

import math


class RateStream:
    """Due steps of one output of rate f: the first step at or after each instant j / f."""

    def __init__(self, name: str, steps_per_sample: float, k: int = 0) -> None:
        if steps_per_sample <= 0.0:
            raise ValueError("steps_per_sample must be positive")
        self.name = name
        self.sps = float(steps_per_sample)
        self.j = 0
        self.next_step = 0
        self.restart(k)

    def _step_of(self, j: int) -> int:
        # the tolerance keeps exactly periodic streams (integer sps) from slipping a step
        return math.ceil(j * self.sps - 1e-7)

    def restart(self, k: int) -> None:
        """Continue the sample grid from step k (sample instants stay on j / f)."""
        self.j = max(0, math.ceil(k / self.sps - 1e-9))
        while self._step_of(self.j) < k:
            self.j += 1
        self.next_step = self._step_of(self.j)

    def pop(self) -> None:
        self.j += 1
        self.next_step = self._step_of(self.j)


class Schedule:
    """The outputs of one timing mode and the steps at which they fall due."""

    def __init__(self, streams: list[RateStream]) -> None:
        self.streams = streams

    def steps_to_next(self, k: int) -> int:
        return max(0, min(s.next_step for s in self.streams) - k)

    def pop_due(self, k: int) -> frozenset[str]:
        due = []
        for s in self.streams:
            if s.next_step <= k:
                due.append(s.name)
                while s.next_step <= k:
                    s.pop()
        return frozenset(due)
