"""What the nodes of the control path report about their timing on /diagnostics, and the one
key-value helper of every node's statuses.

UpdateStats keeps the durations of a node's last updates (a sliding window) with counts of
deadline misses and skipped inputs; ``key_values()`` gives them as diagnostic_msgs/KeyValue
entries with the same keys in every node (``update_*_ms``, ``deadline_misses``,
``skipped_inputs``), so a diagnostics viewer or a bag reader finds them by name.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

#: updates in the window of the reported median, p99 and max
DEFAULT_WINDOW = 250


def kv(key: str, value: object) -> Any:
    """One diagnostic_msgs/KeyValue, the value as text."""
    from diagnostic_msgs.msg import KeyValue

    return KeyValue(key=key, value=str(value))


class UpdateStats:
    """Durations of the last ``window`` updates [s], deadline misses and skipped inputs.

    ``deadline`` [s]: an update that takes longer counts as a miss (None: no deadline).
    """

    def __init__(self, window: int = DEFAULT_WINDOW, deadline: float | None = None) -> None:
        if window < 1:
            raise ValueError(f"window must hold at least one update, got {window}")
        if deadline is not None and not deadline > 0.0:
            raise ValueError(f"deadline must be positive, got {deadline}")
        self.deadline = deadline
        self._durations: deque[float] = deque(maxlen=window)
        self.updates = 0
        self.deadline_misses = 0
        self.skipped_inputs = 0

    def record(self, duration: float) -> None:
        """One update that took ``duration`` s."""
        self._durations.append(float(duration))
        self.updates += 1
        if self.deadline is not None and duration > self.deadline:
            self.deadline_misses += 1

    def skipped(self, count: int = 1) -> None:
        """Inputs that were never taken (replaced by a newer one, or missing from the stream)."""
        if count > 0:
            self.skipped_inputs += int(count)

    def window(self) -> tuple[float, float, float] | None:
        """(median, p99, max) of the window's durations [s], None before the first update."""
        if not self._durations:
            return None
        d = np.fromiter(self._durations, dtype=float)
        return float(np.median(d)), float(np.percentile(d, 99)), float(d.max())

    def key_values(self) -> list[Any]:
        """The figures as KeyValue entries (ms with three decimals)."""
        w = self.window()
        figures = ("none", "none", "none") if w is None else tuple(f"{1e3 * v:.3f}" for v in w)
        return [kv("update_median_ms", figures[0]), kv("update_p99_ms", figures[1]),
                kv("update_max_ms", figures[2]), kv("updates", self.updates),
                kv("deadline_misses", self.deadline_misses),
                kv("skipped_inputs", self.skipped_inputs)]
