"""The realtime timing mode: the plant paced by the wall clock on a thread of its own. No ROS
here.

One simulation thread steps the plant and has the node publish what falls due (pacing.py's
Pacer says which step is due when; more than ``max_lag`` behind, the schedule slips). A command
is validated in the node's callback and handed over through a mailbox; the thread applies the
newest one at its next output event (within ~1 ms of sim time with the default clock_rate), so
commands never wait for the simulation lock. Services take the lock, which the thread holds for
at most ``max_chunk`` sim seconds at a time. The GIL switch interval is lowered to 1 ms so a
busy simulation thread cannot delay the executor's callbacks by 5 ms. The stamp clock
(stamp_clock.py) is anchored with the pacer, so system stamps follow its schedule.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from ccr_common.stamps import StampLike

from .engine import Engine, Hooks, TimingFigures
from .pacing import Pacer
from .params import SimParams
from .simulation import Simulation


class RealtimeEngine(Engine):
    """The simulation thread and the mailbox of commands it takes."""

    def __init__(self, sim: Simulation, params: SimParams, hooks: Hooks,
                 crashed: Callable[[BaseException], None]) -> None:
        """``crashed``: called from the thread with what ended it (the node then shuts down)."""
        super().__init__(sim, params, hooks)
        self.pacer = Pacer(sim.dt, params.real_time_factor, params.overrun_tolerance,
                           params.max_lag)
        self._crashed = crashed
        self._mailbox: deque[tuple[str, np.ndarray, StampLike | None]] = deque()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        # the thread paces itself to the ms: it must not wait Python's default 5 ms for the GIL
        # while the executor's thread runs
        sys.setswitchinterval(0.001)
        self._thread = threading.Thread(target=self._run_guarded, name="ccr_sim", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        super().stop()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def offer(self, mode: str, values: np.ndarray, stamp: StampLike | None = None) -> None:
        """A command parsed for actuation ``mode``, held from the thread's next output event
        (callable from any thread, without the lock); ``stamp``: a tendon command's own (None:
        the servos' states, never reported applied)."""
        self._mailbox.append((mode, values, stamp))

    def set_paused(self, paused: bool) -> float:
        with self.lock:
            self.paused = paused
            self.lock.notify_all()
            return self.sim.t

    def figures(self, wall: float) -> TimingFigures:
        t, p = self.sim.t, self.pacer
        return TimingFigures(self.meter.window(wall, t), self.meter.total(wall, t),
                             overruns=p.overruns, slips=p.slips, lag=p.lag,
                             max_lag=p.max_lag_seen)

    def _run_guarded(self) -> None:
        try:
            self._loop()
        except Exception as exc:  # noqa: BLE001 - a dying sim thread must not leave a silent node
            if not self._stopping.is_set():
                self._crashed(exc)

    def _loop(self) -> None:
        sim, pacer, lock = self.sim, self.pacer, self.lock
        chunk = max(1, round(self.params.max_chunk / sim.dt))
        with lock:
            self._anchor()
            self.hooks.emit(sim.pop_due())
        running = False
        while not self._stopping.is_set():
            if self.paused or sim.diverged:
                with lock:
                    if running:
                        self.meter.stop(time.monotonic(), sim.t)
                        running = False
                    lock.wait(timeout=0.05)
                continue
            if not running:
                with lock:
                    self.meter.start(self._anchor(), sim.t)
                running = True
            now = time.monotonic()
            target = pacer.target(now)
            if target <= sim.k:
                time.sleep(min(0.002, max(0.0, pacer.wall_of(sim.k + 1) - now)))
                continue
            with lock:
                end = sim.k + min(target - sim.k, chunk)
                while sim.k < end and not sim.diverged and not self.paused:
                    if self._mailbox:
                        self._apply_mailbox()
                    sim.advance(end - sim.k)
                    self.hooks.emit(sim.pop_due())
                system_ns = time.time_ns()  # read first: a stamp is never ahead of it
                if pacer.account(time.monotonic(), sim.k):  # slipped: the stamps follow
                    sim.stamps.anchor(sim.k, system_ns)
                self._check_diverged()

    def _anchor(self) -> float:
        """Anchor the pacer and the stamp clock at the current step, now (lock held); returns
        the pacer's wall time."""
        system_ns = time.time_ns()  # read first: a stamp is never ahead of the system time
        wall = time.monotonic()
        self.pacer.anchor(wall, self.sim.k)
        self.sim.stamps.anchor(self.sim.k, system_ns)
        return wall

    def _apply_mailbox(self) -> None:
        """Hold the newest command handed over (the thread, lock held)."""
        newest = None
        while self._mailbox:
            newest = self._mailbox.popleft()
        if newest is not None:
            mode, values, stamp = newest
            if mode == self.sim.actuator.mode:
                self._hold(values, stamp)
            else:  # parsed for the mode before a switch: its numbers mean something else
                self.ignored += 1
