"""The rig loop's latency hop by hop, read from a bag's DDS publish times.

Every hop of the rig's loop stamps what it sends with the stamp of the capture it answers: the
marker frame (or the capture system's subject poses), the bridge's midpoint, the controller's
command and the applier's ccr/command_applied (the driver after its bus write; the simulator
when the plant starts holding the command). Matching the messages of one stamp, each hop's
latency is the difference of their publish times (the recorder keeps each message's DDS source
timestamp, on the publisher's system clock):

- capture -> frame: the frame's publish time minus its stamp (the capture system's own delay),
  where the stamps are on the system clock (the rig, the rehearsal); on a simulator's sim time
  the publish time is placed on /clock's sim time first;
- frame -> midpoint (the bridge), midpoint -> command (the controller: what the rig's 25 Hz
  must hold), command -> applied (the driver's wait and bus write, or the simulator's);
- capture -> applied: the command_applied's own `applied - stamp`, on the stamps' clock (the
  delay the controller's compensation measures).

A midpoint between the controller's first and last command counts as answered when a command of
its stamp was published; an update is late when its midpoint -> command latency exceeds the
period. The figures are p50, p99 and max in ms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ccr_bringup.bag_clock import sim_lag_ms, stamps_on_system_clock
from ccr_common import stamps, topics

#: (label, from, to) of the hops matched by stamp; "capture" is the stamp itself
HOPS = (("capture -> frame", "capture", "frame"),
        ("frame -> midpoint", "frame", "midpoint"),
        ("midpoint -> command", "midpoint", "command"),
        ("command -> applied", "command", "applied"))
#: s, the rig's period: an update longer than this is late
PERIOD = 0.04


@dataclass(frozen=True)
class HopLatency:
    """One hop's latencies [ms] over the stamps seen at both ends."""

    label: str
    samples: int
    p50: float | None = None
    p99: float | None = None
    max: float | None = None

    @classmethod
    def of(cls, label: str, ms: np.ndarray) -> HopLatency:
        if ms.size == 0:
            return cls(label, 0)
        return cls(label, int(ms.size), float(np.percentile(ms, 50)),
                   float(np.percentile(ms, 99)), float(ms.max()))


@dataclass(frozen=True)
class LoopLatency:
    midpoints: int
    answered: int
    late_updates: int
    hops: tuple[HopLatency, ...] = field(default_factory=tuple)
    #: capture -> applied as command_applied reports it (applied - stamp)
    applied_delay: HopLatency | None = None
    #: the controller's skipped midpoints at the end of the run (ccr/loop_timing)
    skipped_inputs: int | None = None
    stamp_clock: str = "system"

    @property
    def answered_fraction(self) -> float | None:
        return self.answered / self.midpoints if self.midpoints else None

    def hop(self, label: str) -> HopLatency:
        for h in self.hops:
            if h.label == label:
                return h
        raise KeyError(label)

    def summary(self) -> dict[str, Any]:
        """The figures for a JSON report."""
        out: dict[str, Any] = {"midpoints": self.midpoints, "answered": self.answered,
                               "answered_fraction": self.answered_fraction,
                               "late_updates": self.late_updates,
                               "skipped_inputs": self.skipped_inputs,
                               "stamp_clock": self.stamp_clock}
        for h in (*self.hops, *([self.applied_delay] if self.applied_delay else [])):
            out[h.label] = {"samples": h.samples, "p50_ms": h.p50, "p99_ms": h.p99,
                            "max_ms": h.max}
        return out

    def format(self) -> str:
        """The table: answered midpoints, then one line per hop."""
        frac = self.answered_fraction
        head = (f"loop latency from the publish times ({self.stamp_clock} stamps): "
                f"{self.answered} of {self.midpoints} midpoints answered"
                + (f" ({100 * frac:.1f} %)" if frac is not None else "")
                + f", {self.late_updates} late (midpoint -> command > {1e3 * PERIOD:g} ms)")
        if self.skipped_inputs is not None:
            head += f", {self.skipped_inputs} skipped by the controller"
        lines = [head, f"  {'hop':<22} {'n':>5} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8}"]
        for h in (*self.hops, *([self.applied_delay] if self.applied_delay else [])):
            if h.samples == 0:
                lines.append(f"  {h.label:<22} {0:>5} {'-':>8} {'-':>8} {'-':>8}")
            else:
                lines.append(f"  {h.label:<22} {h.samples:>5} {h.p50:>8.2f} {h.p99:>8.2f} "
                             f"{h.max:>8.2f}")
        return "\n".join(lines)


def loop_latency(path: str | Path) -> LoopLatency | None:
    """The loop's latency in the bag at path; None when it has no midpoints and commands (a
    lockstep run); BagError on an unreadable bag."""
    from ccr_bringup.bag_reader import BagReader

    reader = BagReader(path)
    recorded = reader.summary().topics
    names = {"frame": topics.find_recorded(recorded, topics.MARKERS)
             or topics.find_recorded(recorded, topics.SUBJECT_POSES),
             "midpoint": topics.find_recorded(recorded, topics.MIDPOINT),
             "command": topics.find_recorded(recorded, topics.TENDON_COMMAND),
             "applied": topics.find_recorded(recorded, topics.COMMAND_APPLIED)}
    clock = topics.find_recorded(recorded, topics.CLOCK)
    timing = topics.find_recorded(recorded, topics.LOOP_TIMING)
    if names["midpoint"] is None or names["command"] is None:
        return None
    by_topic = {t: k for k, t in names.items() if t is not None}
    #: per kind, stamp (ns) -> the first publish time (ns) of that stamp
    published: dict[str, dict[int, int]] = {k: {} for k in names}
    applied_ms: list[float] = []
    ticks: list[tuple[int, float]] = []
    skipped: int | None = None
    wanted = [t for t in (*by_topic, clock, timing) if t]
    for m in reader.messages(wanted):
        if m.topic == clock:
            ticks.append((m.publish_time, stamps.to_seconds(m.message.clock)))
            continue
        if m.topic == timing:
            skipped = int(m.message.skipped_inputs)
            continue
        kind = by_topic[m.topic]
        stamp = _key(stamps.to_ns(m.message.header.stamp))
        if stamp in published[kind]:
            continue  # the same stamp again (a held command re-sent): the first one counts
        published[kind][stamp] = m.publish_time
        if kind == "applied":
            applied_ms.append(1e-6 * (stamps.to_ns(m.message.applied)
                                      - stamps.to_ns(m.message.header.stamp)))
    ticks.sort()
    system = _on_system_clock(ticks, published["midpoint"])
    commands = published["command"]
    if not commands:
        return LoopLatency(midpoints=0, answered=0, late_updates=0,
                           stamp_clock="system" if system else "sim")
    # the controller's run: from its first answer to its last (a graph starts the controller
    # after the bridge and stops it first, so midpoints outside are no one's to answer)
    first, last = min(commands), max(commands)
    mids = {st: ns for st, ns in published["midpoint"].items() if first <= st <= last}
    answered = [st for st in mids if st in commands]
    hops = []
    for label, a, b in HOPS:
        ends = published[b]
        if a == "capture":
            keys = sorted(ends)
            pub = np.array([ends[s] for s in keys], dtype=np.int64)
            st = np.array(keys, dtype=np.int64)
            ms = (1e-6 * (pub - st) if system else
                  sim_lag_ms(ticks, pub, 1e-9 * st))
        else:
            starts = published[a]
            keys = sorted(s for s in starts if s in ends)
            ms = np.array([1e-6 * (ends[s] - starts[s]) for s in keys])
        hops.append(HopLatency.of(label, ms))
    late = sum(1 for st in answered if commands[st] - mids[st] > PERIOD * 1e9)
    return LoopLatency(midpoints=len(mids), answered=len(answered), late_updates=late,
                       hops=tuple(hops),
                       applied_delay=(HopLatency.of("capture -> applied", np.array(applied_ms))
                                      if names["applied"] else None),
                       skipped_inputs=skipped, stamp_clock="system" if system else "sim")


def _key(ns: int) -> int:
    """A stamp's key [ns], rounded to the microsecond: a hop that carried the stamp through
    float seconds still matches (0.2 us is what an epoch time loses there; 25 Hz stamps never
    come nearer each other than that)."""
    return 1000 * round(ns / 1000)


def _on_system_clock(ticks: list[tuple[int, float]], mids: dict[int, int]) -> bool:
    """True when the midpoints' stamps are on the system clock (bag_clock.py); True where the
    bag cannot tell (no /clock: the rig's)."""
    if not ticks or not mids:
        return True
    keys = np.array(sorted(mids), dtype=np.int64)
    return stamps_on_system_clock(ticks, np.array([mids[s] for s in keys], dtype=np.int64),
                                  1e-9 * keys)


def latency_table(latencies: dict[str, LoopLatency]) -> str:
    """One row per run (e.g. per controller): answered midpoints, late updates, and p50 / p99 /
    max of midpoint -> command and command -> applied, and capture -> applied's p50 [ms]."""
    head = (f"{'run':<12} {'answered':>14} {'late':>5} | {'midpoint -> command':^23} | "
            f"{'command -> applied':^23} | {'capture->applied':>16}")
    lines = [head, "-" * len(head)]

    def cells(h: HopLatency | None) -> str:
        if h is None or h.samples == 0:
            return f"{'-':>7} {'-':>7} {'-':>7}"
        return f"{h.p50:>7.2f} {h.p99:>7.2f} {h.max:>7.2f}"

    for name, lat in latencies.items():
        frac = lat.answered_fraction
        answered = f"{lat.answered}/{lat.midpoints}" + (f" {100 * frac:.1f}%" if frac else "")
        applied = lat.applied_delay
        total = "-" if applied is None or applied.samples == 0 else f"{applied.p50:.2f}"
        lines.append(f"{name:<12} {answered:>14} {lat.late_updates:>5} | "
                     f"{cells(lat.hop('midpoint -> command'))} | "
                     f"{cells(lat.hop('command -> applied'))} | {total:>16}")
    lines.append("ms, p50 p99 max from the bags' publish times (ccr_bringup/loop_latency.py); "
                 "late: midpoint -> command above the 40 ms period")
    return "\n".join(lines)
