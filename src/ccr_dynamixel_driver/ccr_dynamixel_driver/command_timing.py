"""The driver's command-timing policy: when the latest command applies, when the servos hold,
when torque goes off, and the ramp back to the commands after a pause.

Pure bookkeeping on times the caller gives (monotonic seconds); no bus, no ROS.

- A command taken at time t is fresh until t + command_timeout; after that the servos hold
  where they are. After torque_off_timeout without a fresh command (once there was one) the
  controller counts as gone and torque goes off.
- ``expire()`` ends the freshness of the command taken so far at once (a reconnect: a command
  from before it is never applied after it); the next one taken is fresh again.
- After a reconnect or a torque release the controller has run on meanwhile, so its next
  command may lie far from where the servos held: ResumeRamp moves the goals there over
  resume_ramp_time instead of in one jump.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


class CommandTiming:
    """Freshness, hold and torque-off timing of the latest command taken."""

    def __init__(self, command_timeout: float, torque_off_timeout: float) -> None:
        self.command_timeout = command_timeout
        self.torque_off_timeout = torque_off_timeout
        self.taken_at: float | None = None
        self._expired = False

    def take(self, now: float) -> None:
        """A command was taken at ``now``."""
        self.taken_at = now
        self._expired = False

    def expire(self) -> None:
        """The command taken so far is not applied again (it keeps timing the torque off)."""
        self._expired = True

    def forget(self) -> None:
        """No command at all (as at start): the servos hold and torque stays as it is."""
        self.taken_at = None
        self._expired = False

    def age(self, now: float) -> float | None:
        """Seconds since the latest command was taken, None before the first."""
        return None if self.taken_at is None else now - self.taken_at

    def fresh(self, now: float) -> bool:
        """Whether the latest command still applies."""
        age = self.age(now)
        return age is not None and not self._expired and age <= self.command_timeout

    def torque_off_due(self, now: float) -> bool:
        """No fresh command for torque_off_timeout, after a first one."""
        age = self.age(now)
        return age is not None and age > self.torque_off_timeout


class ResumeRamp:
    """Goals moved from where the servos held to the commands over ``duration`` seconds."""

    def __init__(self, duration: float) -> None:
        self.duration = duration
        self._pending = False
        self._start = -math.inf
        self._from: list[int | None] = []

    def arm(self) -> None:
        """The next command written starts a ramp from the goals held then."""
        self._pending = True

    def goals(self, targets: Sequence[int | None], held: Sequence[int | None],
              now: float) -> list[int | None]:
        """The goals to write at ``now`` for ``targets``; ``held``: the goals on the servos."""
        if self._pending:
            self._pending = False
            self._start = now
            self._from = list(held)
        if self.duration <= 0.0 or now - self._start >= self.duration:
            return list(targets)
        alpha = (now - self._start) / self.duration
        return [g if g is None or h is None else round(h + alpha * (g - h))
                for g, h in zip(targets, self._from, strict=True)]
