"""Wall-clock pacing of the realtime mode and the real-time factor of both modes. No ROS here."""

from __future__ import annotations

import math


class Pacer:
    """Realtime pacing: step k is due at wall0 + (k - k0) dt / rtf on a monotonic clock.

    An overrun is an episode in which the simulation falls more than ``overrun_tolerance``
    behind that schedule; more than ``max_lag`` behind, the schedule is re-anchored (a slip:
    that sim time is lost for good, so the real-time factor drops below the target).
    """

    def __init__(self, dt: float, rtf: float = 1.0, overrun_tolerance: float = 0.005,
                 max_lag: float = 0.25) -> None:
        self.dt = dt
        self.rtf = rtf
        self.tolerance = overrun_tolerance
        self.max_lag = max_lag
        self.overruns = 0
        self.slips = 0
        self.max_lag_seen = 0.0
        self.lag = 0.0
        self._late = False
        self.wall0 = 0.0
        self.k0 = 0

    def anchor(self, wall: float, k: int) -> None:
        self.wall0, self.k0 = wall, k
        self._late = False
        self.lag = 0.0

    def wall_of(self, k: int) -> float:
        return self.wall0 + (k - self.k0) * self.dt / self.rtf

    def target(self, wall: float) -> int:
        """The last step due by wall time ``wall``."""
        return self.k0 + math.floor((wall - self.wall0) * self.rtf / self.dt + 1e-9)

    def account(self, wall: float, k: int) -> bool:
        """Book the lag after reaching step k at wall time ``wall``; True when the schedule
        slipped (re-anchored at (wall, k))."""
        lag = max(0.0, wall - self.wall_of(k))
        self.lag = lag
        self.max_lag_seen = max(self.max_lag_seen, lag)
        if lag > self.tolerance:
            if not self._late:
                self.overruns += 1
                self._late = True
        else:
            self._late = False
        if lag > self.max_lag:
            self.slips += 1
            self.anchor(wall, k)
            return True
        return False


class RtfMeter:
    """Sim time over wall time, per window and over the whole run, paused time left out."""

    def __init__(self) -> None:
        self._active = False
        self._w_wall = self._w_sim = 0.0  # completed parts of the window
        self._t_wall = self._t_sim = 0.0  # completed parts of the run
        self._wall0 = self._sim0 = 0.0

    def start(self, wall: float, sim: float) -> None:
        if not self._active:
            self._active = True
            self._wall0, self._sim0 = wall, sim

    def stop(self, wall: float, sim: float) -> None:
        if self._active:
            self._fold(wall, sim)
            self._active = False

    def _fold(self, wall: float, sim: float) -> None:
        dw, ds = wall - self._wall0, sim - self._sim0
        self._w_wall += dw
        self._w_sim += ds
        self._t_wall += dw
        self._t_sim += ds
        self._wall0, self._sim0 = wall, sim

    def window(self, wall: float, sim: float) -> float | None:
        """RTF since the previous call (None if no active time passed); starts a new window."""
        if self._active:
            self._fold(wall, sim)
        dw, ds = self._w_wall, self._w_sim
        self._w_wall = self._w_sim = 0.0
        return ds / dw if dw > 0.0 else None

    def total(self, wall: float, sim: float) -> float | None:
        tw, ts = self._t_wall, self._t_sim
        if self._active:
            tw += wall - self._wall0
            ts += sim - self._sim0
        return ts / tw if tw > 0.0 else None
