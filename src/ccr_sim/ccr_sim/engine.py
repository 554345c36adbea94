"""What the simulator's two timing modes share (lockstep.py, realtime.py): the simulation behind
one lock, the pause state, the real-time-factor meter and the node's hooks. No ROS here.

An engine decides when the plant steps, when a command takes effect and which outputs go out;
the node (node.py) turns those into messages (``Hooks``) and owns everything ROS. The lock
guards the simulation: the engine's stepping holds it, and so does every service or parameter
change of the node.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ccr_common.stamps import StampLike

from .pacing import RtfMeter
from .params import SimParams
from .simulation import Simulation


@dataclass(frozen=True)
class Hooks:
    """The node's side of an engine's work."""

    #: publish the outputs due at the plant's current step; returns what was sent (opaque)
    emit: Callable[[frozenset[str]], Sequence[Any]]
    #: the simulation halted (called once per divergence, with its reason)
    diverged: Callable[[str], None]
    #: publish again what ``emit`` sent (lockstep: a boundary that waits, for late joiners)
    repeat: Callable[[Sequence[Any]], None]
    #: a displacement command took effect: (its stamp as given, the stamp [ns] of the plant
    #: step from which the plant holds it, the displacements held)
    applied: Callable[[StampLike, int, np.ndarray], None] = lambda _s, _a, _v: None


@dataclass(frozen=True)
class TimingFigures:
    """How an engine kept its schedule (what /diagnostics reports)."""

    real_time_factor: float | None
    real_time_factor_total: float | None
    overruns: int = 0
    slips: int = 0
    lag: float = 0.0
    max_lag: float = 0.0
    periods: int = 0
    waiting: bool = False
    resends: int = 0


class Engine:
    """A timing mode's driver of the simulation: start, pause, reset, stop."""

    def __init__(self, sim: Simulation, params: SimParams, hooks: Hooks) -> None:
        self.sim = sim
        self.params = params
        self.hooks = hooks
        self.lock = threading.Condition(threading.Lock())
        self.paused = params.start_paused
        self.meter = RtfMeter()
        #: commands handed to the engine that it did not apply (lockstep: not the period's
        #: stamp; realtime: parsed for a mode that was switched away from)
        self.ignored = 0
        #: displacement commands reported applied (Hooks.applied)
        self.applied = 0
        self._stopping = threading.Event()
        self._diverged_reported = False

    def start(self) -> None:
        raise NotImplementedError

    def stop(self) -> None:
        self._stopping.set()
        with self.lock:
            self.lock.notify_all()

    def set_paused(self, paused: bool) -> float:
        """Pause or resume; returns the sim time [s]."""
        raise NotImplementedError

    def reset(self) -> float:
        """Back to the start state (sim time goes on); returns the sim time [s]."""
        with self.lock:
            self._reset_locked()
            self.lock.notify_all()
            return self.sim.t

    def _reset_locked(self) -> None:
        self.sim.reset()
        self._diverged_reported = False

    def figures(self, wall: float) -> TimingFigures:
        """The schedule's figures at wall time ``wall`` (caller holds the lock); starts the
        meter's next window."""
        t = self.sim.t
        return TimingFigures(self.meter.window(wall, t), self.meter.total(wall, t))

    def _hold(self, values: np.ndarray, stamp: StampLike | None) -> None:
        """Hold a parsed command from the current step on (lock held); a displacement command
        with a stamp (from /ccr/tendon_command, not the servos' states) is reported applied."""
        sim = self.sim
        sim.actuator.hold(values)
        if stamp is not None and sim.actuator.mode == "displacement":
            self.applied += 1
            self.hooks.applied(stamp, sim.stamp_ns, np.asarray(values, dtype=float))

    def _check_diverged(self) -> None:
        if self.sim.diverged and not self._diverged_reported:
            self._diverged_reported = True
            self.hooks.diverged(self.sim.diverged)
