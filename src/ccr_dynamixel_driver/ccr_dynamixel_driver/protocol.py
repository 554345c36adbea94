"""DYNAMIXEL Protocol 1.0 and the AX-12A control table.

Everything here is pure data and arithmetic: packet framing with checksums, the control
table (addresses, sizes, access, initial values, value ranges), error-bit decoding and the
tick <-> angle conversions (0..1023 over 300 degrees). Both the SDK-facing bus code and the
bus emulator use it, so the two sides agree on one description of the servo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_SERVO_ID = 0xFD  # IDs 0..253 are addressable; 254 is broadcast

# Instructions (Protocol 1.0)
INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REG_WRITE = 0x04
INST_ACTION = 0x05
INST_FACTORY_RESET = 0x06
INST_SYNC_WRITE = 0x83
INST_BULK_READ = 0x92  # not supported by AX servos

# Status-packet error bits
ERR_VOLTAGE = 0x01
ERR_ANGLE_LIMIT = 0x02
ERR_OVERHEAT = 0x04
ERR_RANGE = 0x08
ERR_CHECKSUM = 0x10
ERR_OVERLOAD = 0x20
ERR_INSTRUCTION = 0x40

ERROR_BIT_NAMES: dict[int, str] = {
    ERR_VOLTAGE: "input_voltage",
    ERR_ANGLE_LIMIT: "angle_limit",
    ERR_OVERHEAT: "overheating",
    ERR_RANGE: "range",
    ERR_CHECKSUM: "checksum",
    ERR_OVERLOAD: "overload",
    ERR_INSTRUCTION: "instruction",
}

#: Hardware alarms: the servo protects itself (Alarm Shutdown) and the driver stops
#: commanding it. The other bits describe a single bad instruction.
HARDWARE_ALARM_BITS = ERR_VOLTAGE | ERR_OVERHEAT | ERR_OVERLOAD

AX12A_MODEL_NUMBER = 12

# AX-12A control table addresses
ADDR_MODEL_NUMBER = 0
ADDR_FIRMWARE_VERSION = 2
ADDR_ID = 3
ADDR_BAUD_RATE = 4
ADDR_RETURN_DELAY = 5
ADDR_CW_ANGLE_LIMIT = 6
ADDR_CCW_ANGLE_LIMIT = 8
ADDR_TEMPERATURE_LIMIT = 11
ADDR_MIN_VOLTAGE_LIMIT = 12
ADDR_MAX_VOLTAGE_LIMIT = 13
ADDR_MAX_TORQUE = 14
ADDR_STATUS_RETURN_LEVEL = 16
ADDR_ALARM_LED = 17
ADDR_SHUTDOWN = 18
ADDR_TORQUE_ENABLE = 24
ADDR_LED = 25
ADDR_CW_COMPLIANCE_MARGIN = 26
ADDR_CCW_COMPLIANCE_MARGIN = 27
ADDR_CW_COMPLIANCE_SLOPE = 28
ADDR_CCW_COMPLIANCE_SLOPE = 29
ADDR_GOAL_POSITION = 30
ADDR_MOVING_SPEED = 32
ADDR_TORQUE_LIMIT = 34
ADDR_PRESENT_POSITION = 36
ADDR_PRESENT_SPEED = 38
ADDR_PRESENT_LOAD = 40
ADDR_PRESENT_VOLTAGE = 42
ADDR_PRESENT_TEMPERATURE = 43
ADDR_REGISTERED = 44
ADDR_MOVING = 46
ADDR_LOCK = 47
ADDR_PUNCH = 48

CONTROL_TABLE_SIZE = 50

#: One READ of this block returns position, speed, load, voltage and temperature.
FEEDBACK_ADDR = ADDR_PRESENT_POSITION
FEEDBACK_LEN = ADDR_PRESENT_TEMPERATURE + 1 - ADDR_PRESENT_POSITION  # 8 bytes

STATUS_RETURN_PING_ONLY = 0
STATUS_RETURN_READ = 1
STATUS_RETURN_ALL = 2


@dataclass(frozen=True)
class Field:
    """One control-table entry."""

    name: str
    address: int
    size: int
    writable: bool
    initial: int
    max_value: int
    eeprom: bool


_F = Field
CONTROL_TABLE: tuple[Field, ...] = (
    _F("model_number", 0, 2, False, AX12A_MODEL_NUMBER, 0xFFFF, True),
    _F("firmware_version", 2, 1, False, 24, 0xFF, True),
    _F("id", 3, 1, True, 1, 253, True),
    _F("baud_rate", 4, 1, True, 1, 254, True),
    _F("return_delay", 5, 1, True, 250, 254, True),
    _F("cw_angle_limit", 6, 2, True, 0, 1023, True),
    _F("ccw_angle_limit", 8, 2, True, 1023, 1023, True),
    _F("temperature_limit", 11, 1, True, 70, 150, True),
    _F("min_voltage_limit", 12, 1, True, 60, 250, True),
    _F("max_voltage_limit", 13, 1, True, 140, 250, True),
    _F("max_torque", 14, 2, True, 1023, 1023, True),
    _F("status_return_level", 16, 1, True, 2, 2, True),
    _F("alarm_led", 17, 1, True, 36, 127, True),
    _F("shutdown", 18, 1, True, 36, 127, True),
    _F("torque_enable", 24, 1, True, 0, 1, False),
    _F("led", 25, 1, True, 0, 1, False),
    _F("cw_compliance_margin", 26, 1, True, 1, 255, False),
    _F("ccw_compliance_margin", 27, 1, True, 1, 255, False),
    _F("cw_compliance_slope", 28, 1, True, 32, 254, False),
    _F("ccw_compliance_slope", 29, 1, True, 32, 254, False),
    _F("goal_position", 30, 2, True, 512, 1023, False),
    _F("moving_speed", 32, 2, True, 0, 1023, False),
    _F("torque_limit", 34, 2, True, 1023, 1023, False),
    _F("present_position", 36, 2, False, 512, 1023, False),
    _F("present_speed", 38, 2, False, 0, 2047, False),
    _F("present_load", 40, 2, False, 0, 2047, False),
    _F("present_voltage", 42, 1, False, 111, 255, False),
    _F("present_temperature", 43, 1, False, 32, 255, False),
    _F("registered", 44, 1, False, 0, 1, False),
    _F("moving", 46, 1, False, 0, 1, False),
    _F("lock", 47, 1, True, 0, 1, False),
    _F("punch", 48, 2, True, 32, 1023, False),
)
del _F

FIELDS_BY_ADDRESS: dict[int, Field] = {f.address: f for f in CONTROL_TABLE}
FIELDS_BY_NAME: dict[str, Field] = {f.name: f for f in CONTROL_TABLE}

# Position and speed scales of the AX-12A (joint mode)
TICKS_MAX = 1023
RANGE_RAD = math.radians(300.0)
RAD_PER_TICK = RANGE_RAD / TICKS_MAX
RPM_PER_SPEED_UNIT = 0.111
RAD_S_PER_SPEED_UNIT = RPM_PER_SPEED_UNIT * 2.0 * math.pi / 60.0
NO_LOAD_SPEED_RPM = 59.0  # at 12 V; Moving Speed 0 means "as fast as the motor goes"
LOAD_FRACTION_PER_UNIT = 1.0 / 1023.0  # about 0.1 % of max torque per unit
DIRECTION_BIT = 0x400  # bit 10 of Present Speed / Present Load: 1 = CW (decreasing ticks)


def checksum(body: bytes | bytearray) -> int:
    """Protocol 1.0 checksum: ones' complement of the low byte of the sum after the header."""
    return (~sum(body)) & 0xFF


def build_packet(servo_id: int, code: int, params: bytes | bytearray = b"") -> bytes:
    """Frame an instruction (code = instruction) or status packet (code = error byte)."""
    if not 0 <= servo_id <= 0xFE:
        raise ValueError(f"servo id {servo_id} outside 0..254")
    length = len(params) + 2
    if length > 0xFF:
        raise ValueError(f"packet too long ({len(params)} parameter bytes)")
    body = bytes([servo_id, length, code]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


def build_sync_write(address: int, data_length: int, items: dict[int, bytes]) -> bytes:
    """SYNC_WRITE instruction: the same register block on several servos, no reply."""
    params = bytearray([address, data_length])
    for servo_id, data in items.items():
        if len(data) != data_length:
            raise ValueError(f"servo {servo_id}: {len(data)} bytes, expected {data_length}")
        params.append(servo_id)
        params.extend(data)
    return build_packet(BROADCAST_ID, INST_SYNC_WRITE, params)


class Packet(NamedTuple):
    """A framed packet: code is the instruction (instruction packets) or the error byte."""

    servo_id: int
    code: int
    params: bytes
    checksum_ok: bool


class PacketParser:
    """Incremental Protocol 1.0 framer for a byte stream.

    Resynchronises on garbage by dropping one byte at a time until a plausible header
    (0xFF 0xFF, id <= 0xFE, length >= 2) is at the front.
    """

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Packet]:
        self._buf.extend(data)
        out: list[Packet] = []
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # keep a trailing 0xFF: it may be the first header byte
                del buf[: max(0, len(buf) - 1)]
                break
            if start:
                del buf[:start]
            if len(buf) < 4:
                break
            servo_id, length = buf[2], buf[3]
            if servo_id == 0xFF or length < 2:
                del buf[0]
                continue
            total = length + 4
            if len(buf) < total:
                break
            body = bytes(buf[2 : total - 1])
            ok = checksum(body) == buf[total - 1]
            out.append(Packet(servo_id, body[2], body[3:], ok))
            del buf[:total]
        return out

    def pending(self) -> int:
        return len(self._buf)


def decode_error_bits(error: int) -> list[str]:
    """Names of the set error bits, lowest bit first."""
    return [name for bit, name in ERROR_BIT_NAMES.items() if error & bit]


def word(lo: int, hi: int) -> int:
    return (lo & 0xFF) | ((hi & 0xFF) << 8)


def word_bytes(value: int) -> bytes:
    return bytes([value & 0xFF, (value >> 8) & 0xFF])


def signed_direction_value(raw: int) -> int:
    """Present Speed/Load: magnitude in bits 0..9, bit 10 set = CW. CCW (increasing ticks) > 0."""
    magnitude = raw & 0x3FF
    return -magnitude if raw & DIRECTION_BIT else magnitude


def encode_direction_value(value: int) -> int:
    magnitude = min(abs(int(value)), 0x3FF)
    return magnitude | DIRECTION_BIT if value < 0 else magnitude


def ticks_to_rad(ticks: float) -> float:
    """Absolute servo angle of a tick count (0 ticks = 0 rad, 1023 ticks = 300 degrees)."""
    return ticks * RAD_PER_TICK


def rad_to_ticks(angle: float) -> float:
    return angle / RAD_PER_TICK


def speed_units_to_ticks_per_s(speed_units: float) -> float:
    """Moving Speed register (0.111 rpm per unit) to ticks per second."""
    return speed_units * RAD_S_PER_SPEED_UNIT / RAD_PER_TICK
