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

The stamps are on the sim's stamp clock: sim time, or (``stamp_clock: system``, the rehearsal
graph) the system time, the clock of the publish times. A bag says which by its stamps: they
are on the system clock when the run's stamped messages lie nearer their publish times than
the sim time /clock had then. On the system clock the window [t0, t1] selects /clock messages
by publish time, and an update's lag is its publish time minus its stamp.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccr_bringup.bag_clock import sim_lag_ms, stamps_on_system_clock
from ccr_common import stamps, topics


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
    #: the clock of the stamps: "sim" or "system" (module docstring)
    stamp_clock: str = "sim"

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
            clock = "sim time" if self.stamp_clock == "sim" else "system time"
            text += (f", update lag {self.update_lag_median_ms:.1f} ms of {clock} (p90 "
                     f"{self.update_lag_p90_ms:.1f}, max {self.update_lag_max_ms:.1f})")
        return text


def run_timing(path: str | Path, t0: float = 0.0, t1: float = float("inf")) -> RunTiming:
    """The bag's timing over stamp time [t0, t1]; BagError on an unreadable bag, ValueError when
    it holds fewer than two /clock messages in the window."""
    from ccr_bringup.bag_reader import BagReader

    reader = BagReader(path)
    recorded = reader.summary().topics
    clock = topics.find_recorded(recorded, topics.CLOCK)
    midpoint = topics.find_recorded(recorded, topics.MIDPOINT)
    state = topics.find_recorded(recorded, topics.CONTROLLER_STATE)
    wanted = [t for t in (clock, midpoint, state) if t]
    ticks: list[tuple[int, float]] = []  # every /clock message: (publish time ns, sim s)
    stamped: list[tuple[str, int, float]] = []  # (topic, publish time ns, stamp s)
    for m in reader.messages(wanted):
        if m.topic == clock:
            ticks.append((m.publish_time, stamps.to_seconds(m.message.clock)))
        else:
            stamped.append((m.topic, m.publish_time, stamps.to_seconds(m.message.header.stamp)))
    ticks.sort()
    system = _on_system_clock(ticks, stamped)
    in_window = [(topic, ns, stamp) for topic, ns, stamp in stamped if t0 <= stamp <= t1]
    n_mid = sum(1 for topic, _, _ in in_window if topic == midpoint)
    updates = [(ns, stamp) for topic, ns, stamp in in_window if topic == state]
    window = [tick for tick in ticks
              if t0 <= (1e-9 * tick[0] if system else tick[1]) <= t1]
    if len(window) < 2:
        raise ValueError(f"{path}: fewer than two {topics.CLOCK} messages between "
                         f"{'system' if system else 'sim'} time {t0:g} and {t1:g} s")
    (wall_a, sim_a), (wall_b, sim_b) = window[0], window[-1]
    lags = _system_lags(updates) if system else _update_lags(ticks, updates)
    return RunTiming(sim_seconds=sim_b - sim_a, wall_seconds=1e-9 * (wall_b - wall_a),
                     clock_messages=len(window), midpoints=n_mid, updates=len(updates),
                     stamp_clock="system" if system else "sim", **lags)


def _on_system_clock(ticks: list[tuple[int, float]],
                     stamped: list[tuple[str, int, float]]) -> bool:
    """True when the stamps are on the system clock (bag_clock.py); False where the bag
    cannot tell."""
    if not ticks or not stamped:
        return False
    return stamps_on_system_clock(ticks, np.array([ns for _, ns, _ in stamped], dtype=np.int64),
                                  np.array([stamp for _, _, stamp in stamped]))


def _lag_figures(ms: np.ndarray) -> dict[str, float | None]:
    if ms.size == 0:
        return {}
    return {"update_lag_median_ms": float(np.median(ms)),
            "update_lag_p90_ms": float(np.percentile(ms, 90)),
            "update_lag_max_ms": float(ms.max())}


def _system_lags(updates: list[tuple[int, float]]) -> dict[str, float | None]:
    """Median, p90 and max of the updates' publish time minus stamp, ms (system stamps)."""
    return _lag_figures(np.array([1e-6 * ns - 1e3 * stamp for ns, stamp in updates]))


def _update_lags(ticks: list[tuple[int, float]], updates: list[tuple[int, float]]
                 ) -> dict[str, float | None]:
    """Median, p90 and max of the updates' sim-time lags, ms, over the updates published
    between the first and the last /clock message (outside them the sim time is not known)."""
    if not updates:
        return {}
    return _lag_figures(sim_lag_ms(ticks, np.array([ns for ns, _ in updates], dtype=np.int64),
                                   np.array([stamp for _, stamp in updates])))
