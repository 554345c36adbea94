"""A Protocol 1.0 AX-12A bus emulator on a Linux pseudo-terminal.

The emulator owns the pty master and one thread that frames instruction packets, applies
them to a per-servo control table and writes status packets back. Any serial client (the
real dynamixel-sdk included) opens the slave side like a USB adapter. The slave is reached
through a stable symlink, so an emulated disconnect (pty torn down, symlink removed) and the
later reconnect (a new pty behind the same symlink) look to the client like a USB adapter
unplugged and plugged back in.

Modelled: PING/READ/WRITE/REG_WRITE/ACTION/FACTORY_RESET/SYNC_WRITE, checksums (a bad
instruction checksum is answered with the checksum error bit), Status Return Level, Return
Delay Time, error bits (input voltage, angle limit, overheating, range, checksum, overload,
instruction), Alarm Shutdown (an alarm in the Shutdown mask sets Torque Limit to 0), and a
first-order position response toward the goal whose speed is capped by Moving Speed.

Fault injection (thread-safe, callable from tests): dropped, late and corrupted replies,
servos going silent, overload, temperature, voltage, load, and bus disconnect.
"""

from __future__ import annotations

import contextlib
import math
import os
import pty
import random
import select
import tempfile
import threading
import time
import tty
from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Self

from ccr_dynamixel_driver import protocol as p

DEFAULT_TIME_CONSTANT = 0.03  # s, first-order lag of the emulated position loop
_SUBSTEP = 0.002  # s, integration step of the position response
_POLL = 0.005  # s, serving thread's select timeout (bounds dynamics/fault latency)
#: instruction packets kept with their arrival times (a few minutes of a 25 Hz driver)
PACKET_LOG_LENGTH = 20000


@dataclass
class ServoCounters:
    """What one emulated servo has seen; tests assert on these."""

    instructions: Counter[int] = field(default_factory=Counter)
    goal_writes: int = 0
    replies: int = 0


class EmulatedServo:
    """Control table and physics of one AX-12A."""

    def __init__(
        self,
        servo_id: int,
        model_number: int = p.AX12A_MODEL_NUMBER,
        position: int = 512,
        time_constant: float = DEFAULT_TIME_CONSTANT,
    ) -> None:
        if not 0 <= servo_id <= p.MAX_SERVO_ID:
            raise ValueError(f"servo id {servo_id} outside 0..{p.MAX_SERVO_ID}")
        self.servo_id = servo_id
        self.model_number = model_number
        self.time_constant = time_constant
        self.table = bytearray(p.CONTROL_TABLE_SIZE)
        self._factory_reset()
        self.position = float(position)
        self._set(p.ADDR_GOAL_POSITION, position)
        self.velocity = 0.0  # ticks/s, CCW (increasing ticks) positive
        self.online = True
        self.overload = False
        self.temperature_c = 32.0
        self.voltage_v = 11.1
        self.load_fraction = 0.0
        self.latched_error = 0
        self.registered: tuple[int, bytes] | None = None
        self.counters = ServoCounters()
        self._last_update = time.monotonic()
        self._refresh_status_registers()

    # --- control table -------------------------------------------------------------
    def _factory_reset(self) -> None:
        for f in p.CONTROL_TABLE:
            self._set(f.address, f.initial, f.size)
        self._set(p.ADDR_MODEL_NUMBER, self.model_number, 2)
        self._set(p.ADDR_ID, self.servo_id, 1)
        self.registered = None

    def _set(self, address: int, value: int, size: int | None = None) -> None:
        size = size if size is not None else p.FIELDS_BY_ADDRESS[address].size
        self.table[address : address + size] = int(value).to_bytes(size, "little")

    def get(self, address: int) -> int:
        """Value of the control-table field starting at address."""
        size = p.FIELDS_BY_ADDRESS[address].size
        return int.from_bytes(self.table[address : address + size], "little")

    def get_field(self, name: str) -> int:
        return self.get(p.FIELDS_BY_NAME[name].address)

    def _check_write(self, address: int, data: bytes) -> tuple[int, bytearray | None]:
        """Validate a write; returns (error bits, new table or None if refused)."""
        if not data or address + len(data) > p.CONTROL_TABLE_SIZE:
            return p.ERR_RANGE, None
        new = bytearray(self.table)
        new[address : address + len(data)] = data
        touched = [
            f
            for f in p.CONTROL_TABLE
            if f.address < address + len(data) and address < f.address + f.size
        ]
        covered = set(range(address, address + len(data)))
        for addr in covered:
            if not any(f.address <= addr < f.address + f.size for f in touched):
                return p.ERR_RANGE, None  # reserved address
        for f in touched:
            value = int.from_bytes(new[f.address : f.address + f.size], "little")
            if not f.writable or f.name == "id" or value > f.max_value:
                return p.ERR_RANGE, None
            if f.eeprom and self.get(p.ADDR_LOCK):
                return p.ERR_RANGE, None
        error = 0
        if p.ADDR_GOAL_POSITION in covered or p.ADDR_GOAL_POSITION + 1 in covered:
            goal = int.from_bytes(new[p.ADDR_GOAL_POSITION : p.ADDR_GOAL_POSITION + 2], "little")
            cw = int.from_bytes(new[p.ADDR_CW_ANGLE_LIMIT : p.ADDR_CW_ANGLE_LIMIT + 2], "little")
            ccw = int.from_bytes(new[p.ADDR_CCW_ANGLE_LIMIT : p.ADDR_CCW_ANGLE_LIMIT + 2], "little")
            if not (cw == 0 and ccw == 0) and not cw <= goal <= ccw:
                error |= p.ERR_ANGLE_LIMIT
        return error, new

    def write(self, address: int, data: bytes, now: float) -> int:
        """Apply a WRITE (or an ACTIONed REG_WRITE); returns the error bits it caused."""
        self.advance(now)
        error, new = self._check_write(address, data)
        if new is None:
            return error
        if address <= p.ADDR_GOAL_POSITION + 1 and address + len(data) > p.ADDR_GOAL_POSITION:
            self.counters.goal_writes += 1
        self.table[:] = new
        self._refresh_status_registers()
        return error

    def read(self, address: int, length: int, now: float) -> tuple[int, bytes]:
        self.advance(now)
        if length == 0 or address + length > p.CONTROL_TABLE_SIZE:
            return p.ERR_RANGE, b""
        return 0, bytes(self.table[address : address + length])

    # --- condition and physics -----------------------------------------------------
    def hardware_alarms(self) -> int:
        bits = 0
        if self.overload:
            bits |= p.ERR_OVERLOAD
        if self.temperature_c > self.get(p.ADDR_TEMPERATURE_LIMIT):
            bits |= p.ERR_OVERHEAT
        volts10 = round(self.voltage_v * 10.0)
        if not self.get(p.ADDR_MIN_VOLTAGE_LIMIT) <= volts10 <= self.get(p.ADDR_MAX_VOLTAGE_LIMIT):
            bits |= p.ERR_VOLTAGE
        return bits

    def _drives(self) -> bool:
        return bool(self.get(p.ADDR_TORQUE_ENABLE)) and self.get(p.ADDR_TORQUE_LIMIT) > 0

    def target(self) -> float:
        goal = self.get(p.ADDR_GOAL_POSITION)
        cw, ccw = self.get(p.ADDR_CW_ANGLE_LIMIT), self.get(p.ADDR_CCW_ANGLE_LIMIT)
        if cw == 0 and ccw == 0:  # wheel mode: no position control
            return self.position
        return float(min(max(goal, cw), ccw))

    def max_speed(self) -> float:
        """Ticks/s: Moving Speed (0.111 rpm/unit) capped by the no-load speed; 0 = uncapped."""
        units = self.get(p.ADDR_MOVING_SPEED)
        rpm = p.NO_LOAD_SPEED_RPM if units == 0 else min(units * p.RPM_PER_SPEED_UNIT,
                                                         p.NO_LOAD_SPEED_RPM)
        return p.speed_units_to_ticks_per_s(rpm / p.RPM_PER_SPEED_UNIT)

    def advance(self, now: float) -> None:
        """Integrate the position response up to time now (monotonic seconds)."""
        dt_total = now - self._last_update
        self._last_update = now
        if self.hardware_alarms() & self.get(p.ADDR_SHUTDOWN):
            self._set(p.ADDR_TORQUE_LIMIT, 0)  # Alarm Shutdown: motor output to 0 %
        if dt_total <= 0.0:
            self._refresh_status_registers()
            return
        if not self._drives():
            self.velocity = 0.0
        else:
            target, vmax = self.target(), self.max_speed()
            tau = max(self.time_constant, 1e-6)
            remaining = dt_total
            while remaining > 1e-12:
                h = min(_SUBSTEP, remaining)
                v = min(max((target - self.position) / tau, -vmax), vmax)
                step = v * h
                if abs(step) >= abs(target - self.position):
                    self.position = target
                else:
                    self.position += step
                self.velocity = v
                remaining -= h
            if abs(target - self.position) < 0.5:
                self.velocity = 0.0
        self._refresh_status_registers()

    def _refresh_status_registers(self) -> None:
        self.position = min(max(self.position, 0.0), float(p.TICKS_MAX))
        self._set(p.ADDR_PRESENT_POSITION, round(self.position))
        speed_units = round(abs(self.velocity) / p.speed_units_to_ticks_per_s(1.0))
        self._set(p.ADDR_PRESENT_SPEED, p.encode_direction_value(
            speed_units if self.velocity >= 0 else -speed_units))
        load = 1023 if self.overload else round(abs(self.load_fraction) * 1023)
        sign = -1 if self.load_fraction < 0 else 1
        self._set(p.ADDR_PRESENT_LOAD, p.encode_direction_value(sign * load))
        self._set(p.ADDR_PRESENT_VOLTAGE, min(255, max(0, round(self.voltage_v * 10.0))))
        self._set(p.ADDR_PRESENT_TEMPERATURE, min(255, max(0, round(self.temperature_c))))
        self._set(p.ADDR_REGISTERED, 1 if self.registered is not None else 0)
        moving = self._drives() and abs(self.target() - self.position) >= 0.5
        self._set(p.ADDR_MOVING, 1 if moving else 0)


class AxBusEmulator:
    """Several emulated AX-12A servos on one pty, served by one thread.

    Use as a context manager or call start()/close(). ``port`` is the stable symlink to
    the current pty slave; hand it to the client as its serial port name. A client in the
    same interpreter shares the GIL with the serving thread; emulator_process.EmulatorProcess
    runs this class in its own process with the same control calls.
    """

    def __init__(
        self,
        ids: Iterable[int] = (1, 2, 3),
        model_number: int = p.AX12A_MODEL_NUMBER,
        models: dict[int, int] | None = None,
        link_path: str | None = None,
        positions: dict[int, int] | None = None,
        time_constant: float = DEFAULT_TIME_CONSTANT,
        seed: int | None = None,
    ) -> None:
        ids = list(ids)
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate servo ids in {ids}")
        models = models or {}
        positions = positions or {}
        self.servos: dict[int, EmulatedServo] = {
            i: EmulatedServo(i, models.get(i, model_number), positions.get(i, 512),
                             time_constant)
            for i in ids
        }
        self._tmpdir: str | None = None
        if link_path is None:
            self._tmpdir = tempfile.mkdtemp(prefix="ccr_dxl_emu_")
            link_path = os.path.join(self._tmpdir, "ttyDXL")
        self.port = link_path
        self.lock = threading.RLock()
        self.stats: Counter[str] = Counter()
        self.instruction_log: list[tuple[int, int]] = []  # (id, instruction), bounded
        self._log_max = 10000
        #: (monotonic time of arrival, id, instruction, parameters) of the newest packets
        self.packet_log: deque[tuple[float, int, int, bytes]] = deque(maxlen=PACKET_LOG_LENGTH)
        self._drop: list[tuple[int | None, int]] = []  # (servo id or None = any, count)
        self._corrupt: list[tuple[int | None, int]] = []
        self._late: list[tuple[int | None, int]] = []
        self._held: list[bytes] = []  # late status packets, sent with the next instruction
        self.drop_rate = 0.0
        self.corrupt_rate = 0.0
        self._rng = random.Random(seed)
        self._master: int | None = None
        self._slave: int | None = None
        self._parser = p.PacketParser()
        self._requests: list[tuple[str, threading.Event]] = []
        self._reconnect_at: float | None = None
        self._wake_r, self._wake_w = os.pipe()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- lifecycle -------------------------------------------------------------------
    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        if self._thread is not None:
            return
        self._open_pty()
        self._thread = threading.Thread(target=self._serve, name="ax-bus-emulator", daemon=True)
        self._thread.start()

    def close(self) -> None:
        if self._stop.is_set():
            return  # already closed: the pipe's fd numbers may belong to someone else now
        self._stop.set()
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._close_pty()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self._tmpdir is not None:
            with contextlib.suppress(OSError):
                os.rmdir(self._tmpdir)

    @property
    def connected(self) -> bool:
        return self._master is not None

    @property
    def slave_path(self) -> str | None:
        return os.ttyname(self._slave) if self._slave is not None else None

    def _open_pty(self) -> None:
        master, slave = pty.openpty()
        # Raw slave: no echo, no line discipline. An echoing pty returns the client's own
        # instruction bytes to it, which the SDK's parser takes for a status packet.
        tty.setraw(slave)
        name = os.ttyname(slave)
        tmp = f"{self.port}.tmp{os.getpid()}"
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        os.symlink(name, tmp)
        os.replace(tmp, self.port)
        self._master, self._slave = master, slave
        self._parser = p.PacketParser()

    def _close_pty(self) -> None:
        with contextlib.suppress(FileNotFoundError, OSError):
            if os.path.islink(self.port):
                os.unlink(self.port)
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None

    # --- fault injection (any thread) -------------------------------------------------
    def disconnect(self, duration: float | None = None, timeout: float = 2.0) -> None:
        """Tear the pty down (client I/O fails, the port path vanishes).

        With a duration, a new pty appears behind the same path after that many seconds;
        otherwise call reconnect().
        """
        self._request("disconnect", timeout)
        with self.lock:
            self._reconnect_at = None if duration is None else time.monotonic() + duration

    def reconnect(self, timeout: float = 2.0) -> None:
        self._request("reconnect", timeout)

    def _request(self, what: str, timeout: float) -> None:
        done = threading.Event()
        with self.lock:
            self._requests.append((what, done))
        os.write(self._wake_w, b"x")
        if not done.wait(timeout):
            raise TimeoutError(f"emulator did not {what} within {timeout} s")

    def drop_replies(self, count: int = 1, servo_id: int | None = None) -> None:
        """Swallow the next count status packets (of servo_id, or of any servo)."""
        with self.lock:
            self._drop.append((servo_id, count))

    def late_replies(self, count: int = 1, servo_id: int | None = None) -> None:
        """Hold the next count status packets back until the next instruction arrives.

        The client times out on them and then finds one in the middle of its next
        transaction, which is what a servo answering too late does to a bus.
        """
        with self.lock:
            self._late.append((servo_id, count))

    def corrupt_replies(self, count: int = 1, servo_id: int | None = None) -> None:
        """Send the next count status packets with a wrong checksum byte."""
        with self.lock:
            self._corrupt.append((servo_id, count))

    def set_online(self, servo_id: int, online: bool) -> None:
        """An offline servo ignores the bus entirely (e.g. unpowered, cable cut)."""
        with self.lock:
            self.servos[servo_id].online = online

    def inject_overload(self, servo_id: int, active: bool = True) -> None:
        with self.lock:
            servo = self.servos[servo_id]
            servo.advance(time.monotonic())
            servo.overload = active
            servo.advance(time.monotonic())

    def set_temperature(self, servo_id: int, celsius: float) -> None:
        with self.lock:
            self.servos[servo_id].temperature_c = celsius
            self.servos[servo_id].advance(time.monotonic())

    def set_voltage(self, servo_id: int, volts: float) -> None:
        with self.lock:
            self.servos[servo_id].voltage_v = volts
            self.servos[servo_id].advance(time.monotonic())

    def set_load(self, servo_id: int, fraction: float) -> None:
        """Signed load as a fraction of max torque (CCW positive)."""
        with self.lock:
            self.servos[servo_id].load_fraction = fraction
            self.servos[servo_id].advance(time.monotonic())

    def register(self, servo_id: int, name: str) -> int:
        """Current value of a control-table field, dynamics brought up to date."""
        with self.lock:
            servo = self.servos[servo_id]
            servo.advance(time.monotonic())
            return servo.get_field(name)

    def set_register(self, servo_id: int, name: str, value: int) -> None:
        """Poke a field directly (bypasses access checks), e.g. to preload a state."""
        with self.lock:
            servo = self.servos[servo_id]
            f = p.FIELDS_BY_NAME[name]
            servo.advance(time.monotonic())
            servo.table[f.address : f.address + f.size] = int(value).to_bytes(f.size, "little")
            if name == "present_position":
                servo.position = float(value)
            servo._refresh_status_registers()

    # --- plain-data queries (the same calls work on an EmulatorProcess) ---------------
    def is_connected(self) -> bool:
        return self.connected

    def get_stats(self) -> dict[str, int]:
        with self.lock:
            return dict(self.stats)

    def counters(self, servo_id: int) -> dict[str, object]:
        """{"instructions": {code: n}, "goal_writes": n, "replies": n} of one servo."""
        with self.lock:
            c = self.servos[servo_id].counters
            return {"instructions": dict(c.instructions), "goal_writes": c.goal_writes,
                    "replies": c.replies}

    def instructions(self) -> list[tuple[int, int]]:
        """(servo id, instruction) of every instruction packet so far (first 10000)."""
        with self.lock:
            return list(self.instruction_log)

    def packets(self, since: float = -math.inf) -> list[tuple[float, int, int, bytes]]:
        """(arrival time on the monotonic clock, servo id, instruction, parameters) of the
        newest instruction packets (PACKET_LOG_LENGTH) that arrived at or after ``since``. The
        time is taken when the packet is parsed, so it bounds from above when it was sent."""
        with self.lock:
            return [entry for entry in self.packet_log if entry[0] >= since]

    def snapshot(self) -> dict[int, dict[str, float | int]]:
        """Plain data of every servo, dynamics brought up to date: the continuous shaft
        position and velocity (ticks, ticks/s), the registers a test or a plant reads, the
        alarm bits and the instruction counts."""
        now = time.monotonic()
        out: dict[int, dict[str, float | int]] = {}
        with self.lock:
            for i, s in self.servos.items():
                s.advance(now)
                out[i] = {"position": s.position, "velocity": s.velocity,
                          "load": 1.0 if s.overload else s.load_fraction,
                          "goal_position": s.get(p.ADDR_GOAL_POSITION),
                          "present_position": s.get(p.ADDR_PRESENT_POSITION),
                          "torque_enable": s.get(p.ADDR_TORQUE_ENABLE),
                          "torque_limit": s.get(p.ADDR_TORQUE_LIMIT),
                          "alarms": s.hardware_alarms(),
                          "goal_writes": s.counters.goal_writes,
                          "pings": s.counters.instructions[p.INST_PING]}
        return out

    def set_fault_rates(self, drop: float | None = None, corrupt: float | None = None) -> None:
        """Random faults: probability per status packet of dropping / corrupting it."""
        with self.lock:
            if drop is not None:
                self.drop_rate = drop
            if corrupt is not None:
                self.corrupt_rate = corrupt

    # --- serving thread --------------------------------------------------------------
    def _serve(self) -> None:
        while not self._stop.is_set():
            with self.lock:
                self._handle_requests()
                master = self._master
            fds = [self._wake_r] + ([master] if master is not None else [])
            try:
                ready, _, _ = select.select(fds, [], [], _POLL)
            except (OSError, ValueError):
                continue
            if self._wake_r in ready:
                with contextlib.suppress(OSError):
                    os.read(self._wake_r, 64)
            if master is not None and master in ready:
                try:
                    data = os.read(master, 4096)
                except OSError:
                    data = b""  # no slave open at the moment (EIO); not a disconnect
                if data:
                    with self.lock:
                        if self._master == master:
                            for packet in self._parser.feed(data):
                                self._handle_packet(packet)
                else:
                    time.sleep(_POLL)

    def _handle_requests(self) -> None:
        now = time.monotonic()
        if self._reconnect_at is not None and now >= self._reconnect_at and not self.connected:
            self._reconnect_at = None
            self._open_pty()
            self.stats["reconnects"] += 1
        while self._requests:
            what, done = self._requests.pop(0)
            if what == "disconnect" and self.connected:
                self._close_pty()
                self.stats["disconnects"] += 1
            elif what == "reconnect" and not self.connected:
                self._reconnect_at = None
                self._open_pty()
                self.stats["reconnects"] += 1
            done.set()

    def _handle_packet(self, packet: p.Packet) -> None:
        now = time.monotonic()
        while self._held and self._master is not None:
            with contextlib.suppress(OSError):
                os.write(self._master, self._held.pop(0))
        self.stats["packets"] += 1
        if len(self.instruction_log) < self._log_max:
            self.instruction_log.append((packet.servo_id, packet.code))
        self.packet_log.append((now, packet.servo_id, packet.code, bytes(packet.params)))
        if not packet.checksum_ok:
            self.stats["bad_checksum_in"] += 1
            servo = self.servos.get(packet.servo_id)
            if servo is not None and servo.online:
                self._reply(servo, packet.code, p.ERR_CHECKSUM, b"")
            return
        inst = packet.code
        self.stats[f"inst_{inst:#04x}"] += 1
        if packet.servo_id == p.BROADCAST_ID:
            self._handle_broadcast(inst, packet.params, now)
            return
        servo = self.servos.get(packet.servo_id)
        if servo is None or not servo.online:
            return
        servo.counters.instructions[inst] += 1
        params = packet.params
        error, data = 0, b""
        if inst == p.INST_PING:
            pass
        elif inst == p.INST_READ and len(params) == 2:
            error, data = servo.read(params[0], params[1], now)
        elif inst == p.INST_WRITE and len(params) >= 2:
            error = servo.write(params[0], bytes(params[1:]), now)
        elif inst == p.INST_REG_WRITE and len(params) >= 2:
            error, new = servo._check_write(params[0], bytes(params[1:]))
            if new is not None:
                servo.registered = (params[0], bytes(params[1:]))
                servo.advance(now)
        elif inst == p.INST_ACTION:
            error = self._action(servo, now)
        elif inst == p.INST_FACTORY_RESET:
            servo._factory_reset()
            servo.advance(now)
        else:
            error = p.ERR_INSTRUCTION
        self._reply(servo, inst, error, data)

    def _handle_broadcast(self, inst: int, params: bytes, now: float) -> None:
        if inst == p.INST_SYNC_WRITE and len(params) >= 2:
            address, length = params[0], params[1]
            body = params[2:]
            if length == 0 or len(body) % (length + 1):
                return
            self.stats["sync_writes"] += 1
            for k in range(0, len(body), length + 1):
                servo = self.servos.get(body[k])
                if servo is not None and servo.online:
                    servo.counters.instructions[inst] += 1
                    # no status packet to a broadcast: the error waits for the next one
                    servo.latched_error |= servo.write(address, bytes(body[k + 1 : k + 1 +
                                                                        length]), now)
        elif inst == p.INST_WRITE and len(params) >= 2:
            for servo in self.servos.values():
                if servo.online:
                    servo.latched_error |= servo.write(params[0], bytes(params[1:]), now)
        elif inst == p.INST_ACTION:
            for servo in self.servos.values():
                if servo.online:
                    servo.latched_error |= self._action(servo, now)

    @staticmethod
    def _action(servo: EmulatedServo, now: float) -> int:
        if servo.registered is None:
            return p.ERR_INSTRUCTION
        address, data = servo.registered
        servo.registered = None
        return servo.write(address, data, now)

    def _take(self, queue: list[tuple[int | None, int]], servo_id: int) -> bool:
        for k, (target, count) in enumerate(queue):
            if target is None or target == servo_id:
                if count <= 1:
                    del queue[k]
                else:
                    queue[k] = (target, count - 1)
                return True
        return False

    def _reply(self, servo: EmulatedServo, inst: int, error: int, data: bytes) -> None:
        level = servo.get(p.ADDR_STATUS_RETURN_LEVEL)
        if inst != p.INST_PING and (level == p.STATUS_RETURN_PING_ONLY or (
                level == p.STATUS_RETURN_READ and inst != p.INST_READ)):
            return
        error |= servo.latched_error | servo.hardware_alarms()
        servo.latched_error = 0
        if self._take(self._drop, servo.servo_id) or (
                self.drop_rate and self._rng.random() < self.drop_rate):
            self.stats["dropped"] += 1
            return
        packet = bytearray(p.build_packet(servo.servo_id, error & 0x7F, data))
        if self._take(self._corrupt, servo.servo_id) or (
                self.corrupt_rate and self._rng.random() < self.corrupt_rate):
            packet[-1] ^= 0x5A
            self.stats["corrupted"] += 1
        if self._take(self._late, servo.servo_id):
            self._held.append(bytes(packet))
            self.stats["late"] += 1
            return
        delay = 2e-6 * servo.get(p.ADDR_RETURN_DELAY)
        if delay > 0.0:
            time.sleep(delay)
        if self._master is None:
            return
        try:
            os.write(self._master, bytes(packet))
        except OSError:
            return
        servo.counters.replies += 1
        self.stats["replies"] += 1
