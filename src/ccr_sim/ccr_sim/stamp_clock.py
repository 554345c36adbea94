"""The clock of the stamps the simulator publishes (``stamp_clock``). No ROS here.

``sim``: a stamp is the sim time of its plant step, k * dt (the clock /clock carries; the graphs
whose nodes run with ``use_sim_time``).

``system``: a stamp is the system time (CLOCK_REALTIME, the clock of a ROS node without
``use_sim_time``) at which the paced plant is at that step: an anchor plus the sim time since it,

    stamp(k) = system_time_at_anchor + (k - k_anchor) * dt / real_time_factor,

in integer nanoseconds. The realtime engine anchors it whenever its pacer anchors (start,
resume after a pause, a slip), so stamp and system time go together the way the pacer keeps sim
time and wall time together; stamps only ever move forward, since the pacer never runs a step
before it is due. A node on the system clock (the rehearsal's bridge, controller and driver, as
on the rig) then reads a stamp's age on its own clock. /clock keeps carrying sim time.
"""

from __future__ import annotations

import time

#: sim: sim time, as /clock | system: the system time of that plant instant (realtime only)
STAMP_CLOCKS: tuple[str, ...] = ("sim", "system")


class StampClock:
    """Stamps [ns] of plant steps on the chosen clock."""

    def __init__(self, kind: str, dt_ns: int, real_time_factor: float = 1.0) -> None:
        if kind not in STAMP_CLOCKS:
            raise ValueError(f"stamp clock {kind!r}: expected one of {STAMP_CLOCKS}")
        self.kind = kind
        self.dt_ns = int(dt_ns)
        self.rtf = float(real_time_factor)
        self.anchor_ns = 0
        self.k0 = 0
        if kind == "system":
            self.anchor(0, time.time_ns())

    @property
    def is_system(self) -> bool:
        return self.kind == "system"

    def anchor(self, k: int, system_ns: int) -> None:
        """Step k is at system time ``system_ns`` (no effect on sim stamps)."""
        self.anchor_ns, self.k0 = int(system_ns), int(k)

    def stamp_ns(self, k: int) -> int:
        if self.kind == "sim":
            return k * self.dt_ns
        steps_ns = (k - self.k0) * self.dt_ns
        return self.anchor_ns + (steps_ns if self.rtf == 1.0 else round(steps_ns / self.rtf))
