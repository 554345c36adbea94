"""Protocol 1.0 framing, checksums, error bits and unit conversions."""

from __future__ import annotations

import math

import pytest

from ccr_dynamixel_driver import protocol as p


def test_checksums_match_the_manual_examples() -> None:
    # instruction/status examples of the ROBOTIS Protocol 1.0 page
    assert p.build_packet(1, p.INST_PING) == bytes([0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB])
    assert p.build_packet(1, p.INST_READ, bytes([0x2B, 0x01])) == bytes(
        [0xFF, 0xFF, 0x01, 0x04, 0x02, 0x2B, 0x01, 0xCC])
    assert p.build_packet(1, 0x00, bytes([0x20])) == bytes(
        [0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB])
    assert p.build_packet(1, 0x24)[-1] == 0xD8
    sync = p.build_sync_write(0x1E, 4, {0: bytes([0x10, 0x00, 0x50, 0x01]),
                                        1: bytes([0x20, 0x02, 0x60, 0x03])})
    assert sync == bytes([0xFF, 0xFF, 0xFE, 0x0E, 0x83, 0x1E, 0x04, 0x00, 0x10, 0x00, 0x50,
                          0x01, 0x01, 0x20, 0x02, 0x60, 0x03, 0x67])


def test_parser_frames_split_and_garbage_streams() -> None:
    parser = p.PacketParser()
    a = p.build_packet(3, p.INST_WRITE, bytes([30, 0x00, 0x02]))
    b = p.build_packet(4, p.INST_PING)
    stream = b"\x00\x13\xff" + a + b
    out = []
    for k in range(0, len(stream), 3):  # fed in small pieces
        out += parser.feed(stream[k : k + 3])
    assert [(q.servo_id, q.code, q.params, q.checksum_ok) for q in out] == [
        (3, p.INST_WRITE, bytes([30, 0, 2]), True), (4, p.INST_PING, b"", True)]
    bad = bytearray(b)
    bad[-1] ^= 1
    (q,) = parser.feed(bytes(bad))
    assert not q.checksum_ok
    assert parser.pending() == 0


def test_error_bits_decode_by_name() -> None:
    assert p.decode_error_bits(0x24) == ["overheating", "overload"]
    assert p.decode_error_bits(0) == []
    assert p.HARDWARE_ALARM_BITS == p.ERR_OVERLOAD | p.ERR_OVERHEAT | p.ERR_VOLTAGE


def test_tick_and_direction_conversions() -> None:
    assert p.ticks_to_rad(1023) == pytest.approx(math.radians(300.0))
    assert p.rad_to_ticks(math.radians(150.0)) == pytest.approx(511.5)
    assert p.signed_direction_value(1024 + 300) == -300
    assert p.signed_direction_value(300) == 300
    assert p.encode_direction_value(-5) == 1029
    # Moving Speed 1 = 0.111 rpm = 0.666 deg/s = 2.27 ticks/s
    assert p.speed_units_to_ticks_per_s(1.0) == pytest.approx(0.666 / (300.0 / 1023.0))


def test_control_table_layout_of_the_ax12a() -> None:
    f = p.FIELDS_BY_NAME
    assert (f["goal_position"].address, f["goal_position"].size) == (30, 2)
    assert (f["present_position"].address, f["torque_enable"].address) == (36, 24)
    assert (f["moving_speed"].address, f["torque_limit"].address) == (32, 34)
    assert (f["return_delay"].address, f["return_delay"].initial) == (5, 250)
    assert f["model_number"].initial == 12
    assert p.FEEDBACK_LEN == 8  # 36..43: position, speed, load, voltage, temperature
