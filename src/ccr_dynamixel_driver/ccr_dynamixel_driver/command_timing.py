"""The driver's command-timing policy: which command is taken, when it applies, when the
servos hold, when torque goes off, and the ramp back to the commands after a pause.

Pure bookkeeping on times the caller gives (monotonic seconds for receipts, integer
nanoseconds on the driver's clock for stamps); no bus, no ROS.

- A command is taken only if it is fresh (``judge``): stamped after the last command taken
  (a controller that re-sends its held command, or a reliable writer resending its history
  after a link cut, never replays old goals), and, with the age check on, stamped within
  command_timeout of the driver's clock (a command that waited somewhere is worthless). The
  age check needs the stamps on the driver's clock: system time on the rig and in the
  rehearsal graph.
- A command taken at time t applies until t + command_timeout (of its receipt); after that the
  servos hold where they are. After torque_off_timeout without a fresh command (once there
  was one) the controller counts as gone and torque goes off.
- ``expire()`` ends the freshness of the command taken so far at once (a reconnect: a command
  from before it is never applied after it); the next one taken is fresh again.
- After a reconnect or a torque release the controller has run on meanwhile, so its next
  command may lie far from where the servos held: ResumeRamp moves the goals there over
  resume_ramp_time instead of in one jump.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence

NS_PER_S = 1_000_000_000


class Verdict(enum.Enum):
    """What the timing policy makes of a command offered to the driver."""

    FRESH = "fresh"
    #: stamped no later than the last command taken
    REPEATED = "repeated"
    #: stamped more than command_timeout before the driver's clock
    STALE = "stale"
    #: stamped more than command_timeout after the driver's clock (the clocks disagree; taking
    #: it would refuse every correctly stamped command after it as older)
    AHEAD = "ahead"


class CommandTiming:
    """Freshness, hold and torque-off timing of the latest command taken.

    ``check_age``: refuse commands stamped more than command_timeout away from the driver's
    clock (off: only the order of the stamps is checked).
    """

    def __init__(self, command_timeout: float, torque_off_timeout: float,
                 check_age: bool = True) -> None:
        self.command_timeout = command_timeout
        self.torque_off_timeout = torque_off_timeout
        self.check_age = check_age
        self.taken_at: float | None = None
        self.last_stamp_ns: int | None = None
        self.refused = {v: 0 for v in Verdict if v is not Verdict.FRESH}
        self._expired = False
        self._timeout_ns = round(command_timeout * NS_PER_S)

    def judge(self, stamp_ns: int, clock_ns: int) -> Verdict:
        """Whether a command stamped ``stamp_ns`` may be taken now (``clock_ns``: the driver's
        clock); a refusal is counted in ``refused``."""
        if self.last_stamp_ns is not None and stamp_ns <= self.last_stamp_ns:
            verdict = Verdict.REPEATED
        elif self.check_age and clock_ns - stamp_ns > self._timeout_ns:
            verdict = Verdict.STALE
        elif self.check_age and stamp_ns - clock_ns > self._timeout_ns:
            verdict = Verdict.AHEAD
        else:
            return Verdict.FRESH
        self.refused[verdict] += 1
        return verdict

    def take(self, now: float, stamp_ns: int | None = None) -> None:
        """A command (stamped ``stamp_ns``, if known) was taken at ``now``."""
        self.taken_at = now
        if stamp_ns is not None:
            self.last_stamp_ns = stamp_ns
        self._expired = False

    def expire(self) -> None:
        """The command taken so far is not applied again (it keeps timing the torque off)."""
        self._expired = True

    def forget(self) -> None:
        """No command at all (as at start): the servos hold and torque stays as it is. The
        last stamp stays: a command from before is still not newer."""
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


class SkippedInputs:
    """Commands a depth-1 queue replaced before the driver took them, counted from the gaps in
    one publisher's sequence numbers (DDS numbers each writer's samples 1, 2, 3, ...)."""

    def __init__(self) -> None:
        self._last: int | None = None

    def note(self, sequence: int | None) -> int:
        """The number of samples skipped before the one numbered ``sequence`` (0 when it is
        unknown, or lower than the last: another writer)."""
        if not sequence or sequence <= 0:
            return 0
        last, self._last = self._last, sequence
        if last is None or sequence <= last:
            return 0
        return sequence - last - 1

    def reset(self) -> None:
        """The next sample starts a new count (the sequence numbers of several writers mix)."""
        self._last = None
