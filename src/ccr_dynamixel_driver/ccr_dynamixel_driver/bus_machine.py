"""The driver's bus state machine: TendonDriver connects, engages, cycles, reconnects and shuts
down one Protocol 1.0 bus of AX-12A servos through the real dynamixel-sdk (bus.py).

A fresh command is written when it is offered (``offer_command``: one SYNC_WRITE of the goals
of every servo that is not in alarm, no read), so it waits for no cycle; which command is
fresh, when the servos hold and when torque goes off are command_timing.py's rules. One cycle
(the node's timer): the holds (a command gone stale: hold the position read then), torque off
after torque_off_timeout without a command (once there was one) and on again, at the present
positions, with the next fresh command, a command that could not be written when it came (a
torque release: the re-arm's writes wait for replies, which the cycle's time is for), then one
READ per servo of the feedback block (position, speed, load, voltage, temperature). A hardware
alarm bit (overload, overheating, input voltage) in any status packet latches that servo as
faulted and it is no longer commanded.

Serial loss (an I/O exception from the port, or no servo answering for several cycles)
switches to reconnecting: the port is reopened with exponential backoff through a new
PortHandler, and commanding resumes only after every ID answers a ping and the start-up
configuration has been applied again; a command received before that is not applied (the
servos hold where they are until the next command arrives), and the goals then move from the
held positions to the commands over resume_ramp_time (the controller ran on meanwhile, so the
first command may lie far from where the servos are; a ramp, not a jump). shutdown() turns
torque off on every servo (each one attempted) and closes the port. Not thread-safe: one thread
drives a TendonDriver.

The steps of start() are separate for the lifecycle node: connect() opens the port, checks
every servo (ping, model number) and turns torque off, engage() writes the start-up
configuration and turns torque on, release() turns torque off and keeps the port open.
"""

from __future__ import annotations

import contextlib
import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    BusLostError,
    DxlBus,
    Reply,
    usb_latency_timer_ms,
)
from ccr_dynamixel_driver.command_timing import CommandTiming, ResumeRamp, Verdict
from ccr_dynamixel_driver.config import DriverConfig

#: Consecutive cycles in which no servo answered before the bus counts as lost.
SILENT_CYCLES_BEFORE_LOST = 5

#: Tries of each start-up transaction: one lost or garbled status packet is no reason to
#: refuse to start (every start-up write is idempotent).
HANDSHAKE_ATTEMPTS = 3


class StartupError(RuntimeError):
    """The bus handshake failed (no answer, wrong model, register not taking a value)."""


class CommandError(ValueError):
    """A TendonCommand that the driver cannot use."""


class DriverState(enum.Enum):
    IDLE = "idle"
    RUNNING = "running"
    RECONNECTING = "reconnecting"
    STOPPED = "stopped"


@dataclass
class ServoStatus:
    """What the driver knows about one servo."""

    servo_id: int
    tendon: str
    index: int
    model_number: int = 0
    present_ticks: int | None = None
    speed_raw: int = 0  # signed, CCW (increasing ticks) positive, 0.111 rpm units
    load_raw: int = 0  # signed, CCW positive, about 0.1 % of max torque per unit
    voltage_v: float = 0.0
    temperature_c: float = 0.0
    goal_ticks: int | None = None
    clamped: bool = False
    last_error: int = 0  # error byte of the latest status packet
    alarm_bits: int = 0  # hardware alarms seen (latched)
    faulted: bool = False
    fresh: bool = False  # this cycle's feedback read succeeded
    last_comm: int = 0
    reads_ok: int = 0
    rx_timeouts: int = 0
    rx_corrupt: int = 0
    rx_other: int = 0
    command_errors: int = 0  # status packets with angle/range/checksum/instruction bits
    clamp_events: int = 0


@dataclass(frozen=True)
class Applied:
    """A fresh command as the bus got it."""

    stamp_ns: int | None  # the command's own stamp (None: taken without one)
    receipt: float  # clock when the command was taken
    written: float  # clock right after its SYNC_WRITE
    applied_ns: int  # the stamp clock right after it
    goal_ticks: tuple[int | None, ...]  # every servo's goal after the write, in config order

    @property
    def latency(self) -> float:
        """Seconds from the command's receipt to the end of its bus write."""
        return self.written - self.receipt


@dataclass(frozen=True)
class Offer:
    """What became of a command offered to the driver."""

    verdict: Verdict
    applied: Applied | None = None  # written at once (else the next cycle writes it, or not)


@dataclass(frozen=True)
class CycleReport:
    state: DriverState
    holding: bool
    command_age: float | None
    duration: float
    cycle_index: int
    message: str
    servos: tuple[ServoStatus, ...] = field(default_factory=tuple)
    applied: Applied | None = None  # a command this cycle wrote (one that waited for it)


class TendonDriver:
    """The driver core; ``bus_factory(port, baud_rate)`` makes the bus (DxlBus by default).

    ``clock``: monotonic seconds (receipts, timeouts, the ramp); ``stamp_clock``: integer
    nanoseconds on the clock of the command stamps (the node's), read right after a write.
    """

    def __init__(
        self,
        config: DriverConfig,
        bus_factory: Callable[[str, int], DxlBus] = DxlBus,
        clock: Callable[[], float] = time.monotonic,
        reconnect_initial: float = 0.1,
        reconnect_max: float = 2.0,
        log: Callable[[str], None] | None = None,
        stamp_clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self.config = config
        self.bus = bus_factory(config.port, config.baud_rate)
        self.clock = clock
        self.stamp_clock = stamp_clock
        self.reconnect_initial = reconnect_initial
        self.reconnect_max = reconnect_max
        self.log = log or (lambda _msg: None)
        self.servos = [ServoStatus(i, t, k) for k, (i, t) in
                       enumerate(zip(config.ids, config.tendons, strict=True))]
        self.state = DriverState.IDLE
        self.message = "not started"
        self.holding = True
        self._command: tuple[int, ...] | None = None
        self._command_clamped: tuple[bool, ...] = ()
        self._command_stamp: int | None = None
        self._command_receipt = -math.inf
        self._pending = False  # the command taken has not been written yet
        self.timing = CommandTiming(config.command_timeout, config.torque_off_timeout,
                                    config.check_stamp_age)
        self.ramp = ResumeRamp(config.resume_ramp_time)
        self._hold_goals: list[int | None] = [None] * len(self.servos)
        self._backoff = reconnect_initial
        self._next_attempt = 0.0
        self._silent_cycles = 0
        self.cycles = 0
        self.sync_writes = 0
        self.commands_accepted = 0
        self.commands_rejected = 0
        self.commands_applied = 0  # fresh commands written to the bus
        self.reconnects = 0
        self.bus_losses = 0
        self.shutdown_results: dict[int, str] = {}
        self._configured = False  # a register was written: shutdown must torque off
        self.torque_released = False  # torque off after torque_off_timeout without commands
        self.torque_releases = 0

    # --- start-up --------------------------------------------------------------------
    def start(self) -> None:
        """connect() then engage(): raises StartupError or BusLostError."""
        self.connect()
        self.engage()

    def connect(self) -> None:
        """Open the port, ping every id and check its model, then torque off in every servo
        (a driver that died may have left it on); nothing is written unless every id answers
        with the right model.

        Raises StartupError (the port is closed again) or BusLostError; the driver stays
        IDLE until engage().
        """
        self.bus.open()
        failures = self._ping_all()
        if not failures:
            failures = [f for s in self.servos if (f := self._ensure_torque_off(s))]
        if failures:
            self.bus.close()
            raise StartupError("; ".join(failures))
        self.message = "connected, not commanding (torque off)"
        ids = ", ".join(f"{s.tendon}=id {s.servo_id}" for s in self.servos)
        self.log(f"AX-12A bus on {self.config.port}: every id answered ({ids})")
        latency = usb_latency_timer_ms(self.config.port)
        if latency is not None and latency > 2:
            self.log(f"warning: USB latency timer of {self.config.port} is {latency} ms; "
                     "each servo read waits for it (set it to 1 ms)")

    def _ensure_torque_off(self, s: ServoStatus) -> str:
        """Torque off, verified by reading it back (a servo whose Status Return Level is
        below 2 does not answer the write); '' when off, else why not."""
        why = ""
        for _ in range(HANDSHAKE_ATTEMPTS):
            self.bus.write(s.servo_id, p.ADDR_TORQUE_ENABLE, 0, 1)
            value, reply = self.bus.read_value(s.servo_id, p.ADDR_TORQUE_ENABLE, 1)
            if reply.ok and value == 0:
                return ""
            why = (f"reads {value}" if reply.ok else self.bus.comm_text(reply.comm))
        return f"servo id {s.servo_id} ({s.tendon}): torque off not confirmed: {why}"

    def engage(self) -> None:
        """Write the start-up configuration and turn torque on; then cycle() commands.

        Raises StartupError or BusLostError; torque may then be on in some servos (release()
        turns it off again).
        """
        self._configure()
        self.state = DriverState.RUNNING
        self.message = "running"
        ids = ", ".join(f"{s.tendon}=id {s.servo_id}" for s in self.servos)
        self.log(f"AX-12A bus on {self.config.port} ready ({ids})")

    def release(self) -> dict[int, str]:
        """Torque off on every servo (each attempted), the port left open; back to IDLE.

        Returns each id's outcome ("ok" when the servo confirmed); the last command is
        dropped, so a later engage() starts by holding position.
        """
        results = {s.servo_id: self._torque_off(s.servo_id) for s in self.servos}
        self.state = DriverState.IDLE
        self._command = None
        self._pending = False
        self.timing.forget()
        self.holding = True
        failed = {i: r for i, r in results.items() if r != "ok"}
        self.message = ("not commanding (torque off)" if not failed else
                        f"not commanding; torque off unconfirmed: {failed}")
        self.log(f"torque off: {results}")
        return results

    def _ping_all(self) -> list[str]:
        failures = []
        for s in self.servos:
            model, reply = self._attempt(lambda s=s: self.bus.ping(s.servo_id))
            if not reply.ok:
                failures.append(f"servo id {s.servo_id} ({s.tendon}) did not answer a ping on "
                                f"{self.config.port}: {self.bus.comm_text(reply.comm)}")
                continue
            s.model_number = model
            if model != p.AX12A_MODEL_NUMBER:
                failures.append(f"servo id {s.servo_id} ({s.tendon}) reports model number "
                                f"{model}, not an AX-12A ({p.AX12A_MODEL_NUMBER}); refusing "
                                "to drive it")
            self._note_error(s, reply.error)
        return failures

    def _configure(self) -> None:
        """Status return, return delay, angle limits, torque limit, speed, goal, torque on."""
        cfg = self.config
        self._configured = True
        for s in self.servos:
            level, reply = self._read_value(s, p.ADDR_STATUS_RETURN_LEVEL, 1)
            self._require(s, reply, "read Status Return Level")
            if level != p.STATUS_RETURN_ALL:
                # below level 2 this WRITE may or may not be answered (the new level may
                # already apply): wait for a reply either way so that no late status packet
                # is taken for the answer to the next READ, then verify
                self.bus.write(s.servo_id, p.ADDR_STATUS_RETURN_LEVEL, p.STATUS_RETURN_ALL, 1)
                self._verify(s, p.ADDR_STATUS_RETURN_LEVEL, 1, p.STATUS_RETURN_ALL,
                             "Status Return Level")
            k = s.index
            self._ensure(s, p.ADDR_RETURN_DELAY, 1, cfg.return_delay, "Return Delay Time")
            self._ensure(s, p.ADDR_CW_ANGLE_LIMIT, 2, cfg.min_ticks[k], "CW Angle Limit")
            self._ensure(s, p.ADDR_CCW_ANGLE_LIMIT, 2, cfg.max_ticks[k], "CCW Angle Limit")
            # An Alarm Shutdown zeroed the Torque Limit; rewriting it would re-arm the servo,
            # so one in alarm stays as the alarm left it (and is never commanded).
            if not s.faulted:
                self._set(s, p.ADDR_TORQUE_LIMIT, 2, cfg.torque_limit, "Torque Limit")
            self._set(s, p.ADDR_MOVING_SPEED, 2, cfg.moving_speed, "Moving Speed")
            present, reply = self._read_value(s, p.ADDR_PRESENT_POSITION, 2)
            self._require(s, reply, "read Present Position")
            s.present_ticks = present
            # goal = where it is, before torque comes on: no jump to a stale goal
            hold = cfg.clamp(k, present)
            self._set(s, p.ADDR_GOAL_POSITION, 2, hold, "Goal Position")
            s.goal_ticks = hold
            self._hold_goals[k] = hold
        for s in self.servos:
            if not s.faulted:
                self._set(s, p.ADDR_TORQUE_ENABLE, 1, 1, "Torque Enable")
        for s in self.servos:
            self._read_feedback(s)
        self.holding = False  # next cycle decides hold vs command afresh
        self._silent_cycles = 0

    def _require(self, s: ServoStatus, reply: Reply, what: str) -> None:
        if not reply.ok:
            raise StartupError(f"servo id {s.servo_id} ({s.tendon}): {what} failed: "
                               f"{self.bus.comm_text(reply.comm)}")
        self._note_error(s, reply.error)

    def _attempt(self, call: Callable[[], tuple[Any, Reply]]) -> tuple[Any, Reply]:
        for _ in range(HANDSHAKE_ATTEMPTS):
            value, reply = call()
            if reply.ok:
                break
        return value, reply

    def _read_value(self, s: ServoStatus, address: int, size: int) -> tuple[int, Reply]:
        return self._attempt(lambda: self.bus.read_value(s.servo_id, address, size))

    def _set(self, s: ServoStatus, address: int, size: int, value: int, name: str) -> None:
        _, reply = self._attempt(lambda: (None, self.bus.write(s.servo_id, address, value,
                                                               size)))
        self._require(s, reply, f"write {name} ({address}) = {value}")
        bad = reply.error & (p.ERR_RANGE | p.ERR_INSTRUCTION | p.ERR_CHECKSUM)
        if bad:
            raise StartupError(f"servo id {s.servo_id} ({s.tendon}): write {name} ({address})"
                               f" = {value} refused: {', '.join(p.decode_error_bits(bad))}")
        self._verify(s, address, size, value, name)

    def _ensure(self, s: ServoStatus, address: int, size: int, value: int, name: str) -> None:
        """EEPROM field: write only when it differs (each write wears the EEPROM)."""
        current, reply = self._read_value(s, address, size)
        self._require(s, reply, f"read {name} ({address})")
        if current != value:
            self._set(s, address, size, value, name)

    def _verify(self, s: ServoStatus, address: int, size: int, value: int,
                name: str = "") -> None:
        got, reply = self._read_value(s, address, size)
        self._require(s, reply, f"read back {name or address}")
        if got != value:
            raise StartupError(f"servo id {s.servo_id} ({s.tendon}): {name or address} reads "
                               f"{got} after writing {value}")

    # --- commands --------------------------------------------------------------------
    def parse_command(self, displacement: Sequence[float],
                      names: Sequence[str] = ()) -> tuple[float, ...]:
        """Tendon displacements (m) in the configured order, matched by name (or by order if
        names is empty); CommandError (counted in commands_rejected) if they cannot be used."""
        n = len(self.servos)
        values = [float(v) for v in displacement]
        if names:
            if len(names) != len(values):
                self.commands_rejected += 1
                raise CommandError(f"{len(names)} names but {len(values)} displacements")
            by_name = dict(zip(names, values, strict=True))
            missing = [t for t in self.config.tendons if t not in by_name]
            if missing:
                self.commands_rejected += 1
                raise CommandError(f"command lacks tendons {missing} (has {list(names)})")
            ordered = [by_name[t] for t in self.config.tendons]
        else:
            if len(values) != n:
                self.commands_rejected += 1
                raise CommandError(f"{len(values)} displacements for {n} tendons and no names")
            ordered = values
        if not all(math.isfinite(v) for v in ordered):
            self.commands_rejected += 1
            raise CommandError(f"non-finite displacement in {ordered}")
        return tuple(ordered)

    def offer_command(self, ordered: Sequence[float], stamp_ns: int, clock_ns: int,
                      now: float | None = None) -> Offer:
        """A parsed command stamped ``stamp_ns``, offered at ``clock_ns`` on the stamps' clock
        (``now``: its receipt on ``clock``). Taken if fresh, and then written at once when the
        servos are under torque and the bus is up (one SYNC_WRITE, no read)."""
        verdict = self.timing.judge(stamp_ns, clock_ns)
        if verdict is not Verdict.FRESH:
            return Offer(verdict)
        self._take(ordered, stamp_ns, self.clock() if now is None else now)
        if self.state is not DriverState.RUNNING or self.torque_released:
            return Offer(verdict)  # the cycle re-arms and writes it, or a reconnect drops it
        try:
            return Offer(verdict, self._write_command(self.clock()))
        except BusLostError as exc:
            self._lost(f"serial I/O failed: {exc}", self.clock())
            return Offer(verdict)

    def set_command(self, displacement: Sequence[float], names: Sequence[str] = (),
                    now: float | None = None) -> None:
        """Take a command without a stamp (no freshness check); the next cycle() writes it."""
        self._take(self.parse_command(displacement, names), None,
                   self.clock() if now is None else now)

    def hold_now(self) -> None:
        """The command taken so far applies no more: the next cycle holds position (torque
        goes off torque_off_timeout after that command, unless a fresh one comes)."""
        self.timing.expire()

    def _take(self, ordered: Sequence[float], stamp_ns: int | None, now: float) -> None:
        goals = [self.config.goal_ticks(k, v) for k, v in enumerate(ordered)]
        self._command = tuple(g for g, _ in goals)
        self._command_clamped = tuple(c for _, c in goals)
        self._command_stamp = stamp_ns
        self._command_receipt = now
        self._pending = True
        self.timing.take(now, stamp_ns)
        self.commands_accepted += 1

    def _write_command(self, now: float) -> Applied:
        """The command taken, through any resume ramp, in one SYNC_WRITE."""
        assert self._command is not None
        targets = self.ramp.goals(self._command, [s.goal_ticks for s in self.servos], now)
        self._write_goals(targets, self._command_clamped)
        applied = Applied(self._command_stamp, self._command_receipt, self.clock(),
                          self.stamp_clock(), tuple(s.goal_ticks for s in self.servos))
        self._pending = False
        self.holding = False
        self.commands_applied += 1
        return applied

    def _write_goals(self, targets: Sequence[int | None], clamped: Sequence[bool]) -> None:
        """One SYNC_WRITE of the targets of the servos not in alarm."""
        goals: dict[int, int] = {}
        for s in self.servos:
            target = targets[s.index]
            if s.faulted or target is None:
                continue
            goals[s.servo_id] = target
            if clamped[s.index] and not s.clamped:
                s.clamp_events += 1
            s.clamped = clamped[s.index]
        if goals:
            self.bus.sync_write_goals(goals)
            self.sync_writes += 1
            for s in self.servos:
                if s.servo_id in goals:
                    s.goal_ticks = goals[s.servo_id]

    def command_age(self, now: float) -> float | None:
        return self.timing.age(now)

    # --- the cycle -------------------------------------------------------------------
    def cycle(self, now: float | None = None) -> CycleReport:
        t0 = time.perf_counter()
        now = self.clock() if now is None else now
        self.cycles += 1
        applied = None
        if self.state is DriverState.RECONNECTING:
            self._try_reconnect(now)
        elif self.state is DriverState.RUNNING:
            try:
                applied = self._run_cycle(now)
            except BusLostError as exc:
                self._lost(f"serial I/O failed: {exc}", now)
        return CycleReport(self.state, self.holding, self.command_age(now),
                           time.perf_counter() - t0, self.cycles, self.message,
                           tuple(replace(s) for s in self.servos), applied)  # snapshots

    def _run_cycle(self, now: float) -> Applied | None:
        age = self.command_age(now)
        fresh = self.timing.fresh(now)
        if self.torque_released:
            if not fresh:
                self._read_all(now)
                return None
            self._rearm()
        elif self.timing.torque_off_due(now):
            assert age is not None
            self._release_torque(age)
            self._read_all(now)
            return None
        applied = None
        if fresh:
            if self._pending:
                applied = self._write_command(now)
        else:
            if not self.holding:
                # stale or no command: freeze where the servos are now
                for s in self.servos:
                    if s.present_ticks is not None:
                        self._hold_goals[s.index] = self.config.clamp(s.index, s.present_ticks)
                    else:
                        self._hold_goals[s.index] = s.goal_ticks
                self.holding = True
                if age is not None:
                    why = (f"no fresh command for {age:.3f} s (command_timeout "
                           f"{self.config.command_timeout:g} s)"
                           if age > self.config.command_timeout
                           else "the last command applies no more")
                    self.log(f"{why}: holding position")
            self._write_goals(self._hold_goals, [False] * len(self.servos))
        self._read_all(now)
        return applied

    def _read_all(self, now: float) -> None:
        """The feedback read of every servo; the bus counts as lost after silent cycles."""
        answered = 0
        for s in self.servos:
            if self._read_feedback(s):
                answered += 1
        if answered == 0:
            self._silent_cycles += 1
            if self._silent_cycles >= SILENT_CYCLES_BEFORE_LOST:
                self._lost(f"no servo answered for {self._silent_cycles} cycles", now)
                return
        else:
            self._silent_cycles = 0
        faulted = [s.tendon for s in self.servos if s.faulted]
        if self.torque_released:
            self.message = (f"torque off: no command for over "
                            f"{self.config.torque_off_timeout:g} s")
        else:
            self.message = ("holding position (no fresh command)" if self.holding
                            else "running")
        if faulted:
            self.message += f"; not commanding {faulted} (servo alarm)"

    def _release_torque(self, age: float) -> None:
        """No command for torque_off_timeout: the controller is gone; let go of the arms."""
        for s in self.servos:  # a servo in alarm too: limp is its safe state
            self._write(s, p.ADDR_TORQUE_ENABLE, 0, 1)
        self.torque_released = True
        self.torque_releases += 1
        self.log(f"no fresh command for {age:.3f} s (torque_off_timeout "
                 f"{self.config.torque_off_timeout} s): torque off on every servo")

    def _write(self, s: ServoStatus, address: int, value: int, size: int) -> None:
        """A running-time register write, retried like the start-up ones (a lost status
        packet is no reason to leave a servo as it was)."""
        _, reply = self._attempt(lambda: (None, self.bus.write(s.servo_id, address, value,
                                                               size)))
        if reply.ok:
            self._note_error(s, reply.error)

    def _rearm(self) -> None:
        """A fresh command after a torque release: goal = where each servo is, torque on."""
        for s in self.servos:
            if s.faulted or s.present_ticks is None:
                continue
            hold = self.config.clamp(s.index, s.present_ticks)
            self._write(s, p.ADDR_GOAL_POSITION, hold, 2)
            self._write(s, p.ADDR_TORQUE_ENABLE, 1, 1)
            s.goal_ticks = hold
        self.torque_released = False
        self.ramp.arm()
        self.log("fresh command: torque on again at the present positions")

    def _read_feedback(self, s: ServoStatus) -> bool:
        reply = self.bus.read(s.servo_id, p.FEEDBACK_ADDR, p.FEEDBACK_LEN)
        s.last_comm = reply.comm
        s.fresh = reply.ok
        if not reply.ok:
            if reply.comm == COMM_RX_TIMEOUT:
                s.rx_timeouts += 1
            elif reply.comm == COMM_RX_CORRUPT:
                s.rx_corrupt += 1
            else:
                s.rx_other += 1
            return False
        d = reply.data
        s.reads_ok += 1
        s.present_ticks = p.word(d[0], d[1])
        s.speed_raw = p.signed_direction_value(p.word(d[2], d[3]))
        s.load_raw = p.signed_direction_value(p.word(d[4], d[5]))
        s.voltage_v = d[6] / 10.0
        s.temperature_c = float(d[7])
        self._note_error(s, reply.error)
        return True

    def _note_error(self, s: ServoStatus, error: int) -> None:
        s.last_error = error
        alarms = error & p.HARDWARE_ALARM_BITS
        if alarms:
            if not s.faulted:
                self.log(f"servo id {s.servo_id} ({s.tendon}) alarm "
                         f"{p.decode_error_bits(alarms)}: no longer commanded")
            s.alarm_bits |= alarms
            s.faulted = True
        if error & ~p.HARDWARE_ALARM_BITS:
            s.command_errors += 1

    # --- serial loss -----------------------------------------------------------------
    def _lost(self, why: str, now: float) -> None:
        self.bus.close()
        self.bus_losses += 1
        self.state = DriverState.RECONNECTING
        self.message = f"reconnecting: {why}"
        self._backoff = self.reconnect_initial
        self._next_attempt = now + self._backoff
        for s in self.servos:
            s.fresh = False
        self.log(f"bus lost ({why}); reopening with backoff")

    def _try_reconnect(self, now: float) -> None:
        if now < self._next_attempt:
            return
        try:
            if not self.bus.is_open:
                self.bus.open()
            failures = self._ping_all()
            if failures:
                self.message = "reconnecting: " + "; ".join(failures)
            else:
                self._configure()
                self.state = DriverState.RUNNING
                self.torque_released = False  # _configure turned torque on
                self.timing.expire()  # what came while the bus was down is not replayed
                self.ramp.arm()
                self.reconnects += 1
                self.message = "running (reconnected)"
                self.log(f"bus {self.config.port} back; every id answered; resuming")
                return
        except (BusLostError, StartupError) as exc:
            if isinstance(exc, BusLostError):
                self.bus.close()
            self.message = f"reconnecting: {exc}"
        self._next_attempt = now + self._backoff
        self._backoff = min(self._backoff * 2.0, self.reconnect_max)

    # --- shutdown --------------------------------------------------------------------
    def shutdown(self) -> dict[int, str]:
        """Torque off on every servo (each attempted, one retry), then close the port."""
        if self.state is DriverState.STOPPED:
            return self.shutdown_results
        results: dict[int, str] = {}
        if not self._configured:
            # refused before any write (e.g. wrong model): leave the devices alone
            self.bus.close()
            self.state = DriverState.STOPPED
            self.shutdown_results = {s.servo_id: "never configured" for s in self.servos}
            return self.shutdown_results
        for s in self.servos:
            results[s.servo_id] = self._torque_off(s.servo_id)
        if any(r != "ok" for r in results.values()) and self.bus.is_open:
            # last resort for servos that did not confirm: broadcast, no reply
            with contextlib.suppress(BusLostError):
                self.bus.write_no_reply(p.BROADCAST_ID, p.ADDR_TORQUE_ENABLE, 0, 1)
        self.bus.close()
        self.state = DriverState.STOPPED
        self.message = "stopped (torque off)"
        self.shutdown_results = results
        self.log(f"torque off: {results}; port closed")
        return results

    def _torque_off(self, servo_id: int) -> str:
        outcome = "not attempted"
        for _attempt in range(HANDSHAKE_ATTEMPTS):
            try:
                if not self.bus.is_open:
                    self.bus.open()
                reply = self.bus.write(servo_id, p.ADDR_TORQUE_ENABLE, 0, 1)
            except BusLostError as exc:
                outcome = f"port failed: {exc}"
                continue
            if reply.ok:
                return "ok"
            outcome = self.bus.comm_text(reply.comm) or f"comm {reply.comm}"
        return outcome

