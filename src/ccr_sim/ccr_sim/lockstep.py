"""The lockstep (deterministic) timing mode: its matching rule and its engine. No ROS here.

The control period Tc is an integer multiple N of dt. At each period boundary t_k = k Tc the
simulator publishes the plant state and (with ``publish_midpoint``) the midpoint, both stamped
t_k; markers and /clock fall due on their own rates (``marker_rate``, ``clock_rate``) as in
realtime mode. It then waits. The command for period k is the first tendon command whose
``header.stamp`` equals t_k exactly (nanoseconds): a controller answers the state stamped t_k
with a command carrying the state's stamp. Commands stamped before t_k are stale and ignored;
later stamps cannot be right and are ignored too; a second command for t_k is ignored (the first
one wins). A matching command that fails validation still ends the wait, and the period runs
with the last valid command (so a bad command cannot stall the run). Then N steps run under the
zero-order hold, and the next boundary is published. Nothing depends on wall time, so a run is
the same message for message, run to run (a re-publication while waiting, for late joiners,
repeats the boundary's messages unchanged). Pause holds the run at a boundary. Reset replaces
the state and re-sends the boundary's messages with the same stamp and the reset state; a
command already matched for that stamp stays matched.

No simulation thread: the callback of the matching command runs the period and publishes the
next boundary itself (one thread hand-over less per period), and the node's steady timer calls
``resend_if_waiting``. The protocol: docs/lockstep.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ccr_common.stamps import StampLike, to_ns

from .engine import Engine, Hooks, TimingFigures
from .params import SimParams
from .simulation import Simulation


class LockstepGate:
    """Lockstep matching: the command for the period that starts at t_k carries stamp t_k."""

    def __init__(self) -> None:
        self.stamp_ns: int | None = None
        self.matched = False
        self.stale = 0
        self.future = 0
        self.duplicates = 0

    def open(self, stamp_ns: int) -> None:
        self.stamp_ns = stamp_ns
        self.matched = False

    def offer(self, stamp_ns: int) -> str:
        """'match' (caller applies it, then calls accept), 'stale', 'future', 'duplicate'."""
        if self.stamp_ns is None or stamp_ns < self.stamp_ns:
            self.stale += 1
            return "stale"
        if stamp_ns > self.stamp_ns:
            self.future += 1
            return "future"
        if self.matched:
            self.duplicates += 1
            return "duplicate"
        return "match"

    def accept(self) -> None:
        self.matched = True


class LockstepEngine(Engine):
    """Runs one control period per matching command (callers: the node's callbacks)."""

    def __init__(self, sim: Simulation, params: SimParams, hooks: Hooks) -> None:
        super().__init__(sim, params, hooks)
        self.gate = LockstepGate()
        self.periods = 0
        self.resends = 0
        self._boundary: Sequence[Any] = []  # what was sent at the last boundary
        self._boundary_wall = 0.0
        self._first_boundary_due = False  # started paused: t = 0 not sent yet

    @property
    def resend_check_period(self) -> float:
        """s of wall time between the node's calls of resend_if_waiting."""
        return min(0.05, self.params.lockstep_resend_period / 2.0)

    def start(self) -> None:
        with self.lock:
            # started paused: the first boundary (t = 0) goes out at ~/pause false. Sent now,
            # it would be answered now, before whoever unpauses has seen the graph wired (a
            # recorder not yet matched to the controller lost the run's first update)
            self._first_boundary_due = True
            if not self.paused:
                self._resume()

    def offer(self, stamp: StampLike, values: Callable[[], np.ndarray | None]) -> str:
        """A command with this stamp: 'match' (``values()`` parsed it, None when it was refused;
        the period runs), or why it was ignored: 'stale', 'future', 'duplicate'."""
        with self.lock:
            verdict = self.gate.offer(to_ns(stamp))
            if verdict != "match":
                self.ignored += 1
                return verdict
            parsed = values()
            if parsed is not None:
                self._hold(parsed, stamp)
            self.gate.accept()
            self._run_period()
            return verdict

    def set_paused(self, paused: bool) -> float:
        with self.lock:
            self.paused = paused
            if paused:
                self.meter.stop(time.monotonic(), self.sim.t)
            else:
                self._resume()
            self.lock.notify_all()
            return self.sim.t

    def _reset_locked(self) -> None:
        super()._reset_locked()
        if not self._first_boundary_due:
            # Re-send the period start with the reset state, same stamp. The gate is left as it
            # is: a command already matched for this stamp stays matched (and the period runs
            # from the reset state with zero tension), otherwise the controller's answer to
            # either message matches. No controller can stall.
            self._boundary = self.hooks.emit(frozenset({"boundary"}))
            self._boundary_wall = time.monotonic()
            self._run_period()  # a command matched before the reset: the period runs

    def resend_if_waiting(self) -> None:
        """Re-send a boundary that has waited lockstep_resend_period (for late joiners)."""
        with self.lock:
            now = time.monotonic()
            if (self.gate.matched or self.paused or self.sim.diverged
                    or now - self._boundary_wall <= self.params.lockstep_resend_period):
                return
            self.hooks.repeat(self._boundary)
            self._boundary_wall = now
            self.resends += 1

    def figures(self, wall: float) -> TimingFigures:
        t = self.sim.t
        return TimingFigures(self.meter.window(wall, t), self.meter.total(wall, t),
                             periods=self.periods, waiting=not self.gate.matched,
                             resends=self.resends)

    def _resume(self) -> None:
        """Run on (caller holds the lock): the first boundary if it is still due, then the
        period whose command came while paused."""
        self.meter.start(time.monotonic(), self.sim.t)
        if self._first_boundary_due:
            self._first_boundary_due = False
            self._open_boundary(self.hooks.emit(self.sim.pop_due()))
        self._run_period()

    def _run_period(self) -> None:
        """If the period's command is in and the sim may run: its N steps and the next
        boundary (caller holds the lock)."""
        sim = self.sim
        if (self._stopping.is_set() or not self.gate.matched or self.paused
                or sim.diverged):
            return
        steps = self.params.period_steps
        target = (sim.k // steps + 1) * steps  # the next boundary on the grid
        while sim.k < target and not sim.diverged:
            sim.advance(target - sim.k)
            due = sim.pop_due()
            sent = self.hooks.emit(due)
            if "boundary" in due:
                self.periods += 1
                self._open_boundary(sent)
        self._check_diverged()

    def _open_boundary(self, sent: Sequence[Any]) -> None:
        self._boundary = sent
        self._boundary_wall = time.monotonic()
        self.gate.open(self.sim.t_ns)
