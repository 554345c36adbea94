"""How a recorded graph run kept time, read from its bag alone.

- Real-time factor: the sim time each /clock message carries against the wall time its
  publisher stamped it with (the MCAP publish time), from the first to the last /clock message
  inside a window of sim time. 1 is real time; a lockstep graph runs below it.
- Midpoints answered: controller updates per midpoint measurement in the same window (the rig's
  graphs, where the controller answers each /ccr/midpoint with one update). Below 1 the
  controller could not keep up with the measurements; None where the bag has no midpoints
  (the lockstep graph's controller closes its loop on the plant state instead).
- Update lag: for each controller update, the sim time at which it was published (its publish
  time placed on /clock's sim time against publish time, linearly between /clock messages)
  minus its stamp, the stamp of the measurement it answers. In the rig's graphs that is the
  markers' path through the bridge and the controller, in sim time: the plant moves on while
  it runs, so a loaded machine can keep real time (a factor of 1) and still control later.
  About 0 in the lockstep graph, whose sim waits for each update.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccr_common import topics


@dataclass(frozen=True)
class RunTiming:
    sim_seconds: float
    wall_seconds: float
    clock_messages: int
    midpoints: int
    updates: int
    #: sim-time lag of the controller's updates after their stamps, ms (None without updates)
    update_lag_median_ms: float | None = None
    update_lag_p90_ms: float | None = None
    update_lag_max_ms: float | None = None

    @property
    def real_time_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("nan")

    @property
    def midpoints_answered(self) -> float | None:
        return self.updates / self.midpoints if self.midpoints else None

    def summary(self) -> dict[str, Any]:
        """The figures for a JSON report."""
        return {**asdict(self), "real_time_factor": self.real_time_factor,
                "midpoints_answered": self.midpoints_answered}

    def format(self) -> str:
        text = (f"real-time factor {self.real_time_factor:.4f} ({self.sim_seconds:.2f} s of sim "
                f"time in {self.wall_seconds:.2f} s from /clock's publish times)")
        if self.midpoints:
            text += f", {self.updates} controller updates for {self.midpoints} midpoints"
        if self.update_lag_median_ms is not None:
            text += (f", update lag {self.update_lag_median_ms:.1f} ms of sim time (p90 "
                     f"{self.update_lag_p90_ms:.1f}, max {self.update_lag_max_ms:.1f})")
        return text


def _seconds(stamp: Any) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def run_timing(path: str | Path, t0: float = 0.0, t1: float = float("inf")) -> RunTiming:
    """The bag's timing over sim time [t0, t1]; BagError on an unreadable bag, ValueError when
    it holds fewer than two /clock messages in the window."""
    from ccr_bringup.bag import BagReader

    reader = BagReader(path)
    recorded = reader.summary().topics
    clock = topics.find_recorded(recorded, topics.CLOCK)
    midpoint = topics.find_recorded(recorded, topics.MIDPOINT)
    state = topics.find_recorded(recorded, topics.CONTROLLER_STATE)
    wanted = [t for t in (clock, midpoint, state) if t]
    first = last = None
    n_clock = n_mid = 0
    ticks: list[tuple[int, float]] = []  # every /clock message: (publish time ns, sim s)
    updates: list[tuple[int, float]] = []  # updates in the window: (publish time ns, stamp s)
    for m in reader.messages(wanted):
        if m.topic == clock:
            t = _seconds(m.message.clock)
            ticks.append((m.publish_time, t))
            if t0 <= t <= t1:
                n_clock += 1
                point = (m.publish_time * 1e-9, t)
                first = point if first is None else first
                last = point
            continue
        stamp = _seconds(m.message.header.stamp)
        if t0 <= stamp <= t1:
            if m.topic == midpoint:
                n_mid += 1
            else:
                updates.append((m.publish_time, stamp))
    if first is None or last is None or n_clock < 2:
        raise ValueError(f"{path}: fewer than two {topics.CLOCK} messages between sim time "
                         f"{t0:g} and {t1:g} s")
    return RunTiming(sim_seconds=last[1] - first[1], wall_seconds=last[0] - first[0],
                     clock_messages=n_clock, midpoints=n_mid, updates=len(updates),
                     **_update_lags(ticks, updates))


def _update_lags(ticks: list[tuple[int, float]], updates: list[tuple[int, float]]
                 ) -> dict[str, float | None]:
    """Median, p90 and max of the updates' sim-time lags, ms, over the updates published
    between the first and the last /clock message (outside them the sim time is not known)."""
    ticks = sorted(ticks)
    base = ticks[0][0]  # publish times from it: seconds since the epoch lose the microseconds
    wall = np.array([1e-9 * (ns - base) for ns, _ in ticks])
    sim = np.array([t for _, t in ticks])
    lags = [float(np.interp(1e-9 * (ns - base), wall, sim)) - stamp
            for ns, stamp in updates if ticks[0][0] <= ns <= ticks[-1][0]]
    if not lags:
        return {}
    ms = 1e3 * np.asarray(lags)
    return {"update_lag_median_ms": float(np.median(ms)),
            "update_lag_p90_ms": float(np.percentile(ms, 90)),
            "update_lag_max_ms": float(ms.max())}
