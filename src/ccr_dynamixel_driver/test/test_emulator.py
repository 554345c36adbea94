"""The bus emulator, exercised through the real dynamixel-sdk over the pty.

Most tests use the emulator in its own process (the conftest fixture); the last ones run
AxBusEmulator as a thread of this process, the form a test or tool can also use.

Also pins down the SDK 4.1.0 behaviour the driver is built around (busy handler after an
I/O exception, the ~34 ms reply timeout, ping = PING + READ of the model number).
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import termios
import time
from collections.abc import Iterator

import dynamixel_sdk as sdk
import dynamixel_sdk.port_handler as sdk_port_handler
import pytest

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus import COMM_RX_MISMATCH, DxlBus
from ccr_dynamixel_driver.emulator import AxBusEmulator
from ccr_dynamixel_driver.emulator_process import EmulatorProcess

PH = sdk.PacketHandler(1.0)


@pytest.fixture
def port(emulator: EmulatorProcess) -> Iterator[sdk.PortHandler]:
    handler = sdk.PortHandler(emulator.port)
    assert handler.openPort()
    assert handler.setBaudRate(1_000_000)
    yield handler
    with contextlib.suppress(Exception):
        handler.closePort()


def test_ping_reports_model_and_absent_id_times_out(port: sdk.PortHandler,
                                                     emulator: EmulatorProcess) -> None:
    assert PH.ping(port, 2) == (12, sdk.COMM_SUCCESS, 0)
    t0 = time.perf_counter()
    model, comm, _ = PH.ping(port, 9)
    waited = time.perf_counter() - t0
    assert (model, comm) == (0, sdk.COMM_RX_TIMEOUT)
    # a missing reply costs the SDK's whole window: 2 * LATENCY_TIMER + 2 ms + wire time
    # (34 ms with the SDK's default LATENCY_TIMER of 16 ms; the conftest widens it)
    window = (2.0 * sdk_port_handler.LATENCY_TIMER + 2.0) * 1e-3
    assert window - 0.001 < waited < window + 0.2
    # the SDK's Protocol 1.0 ping is a PING followed by a READ of address 0
    assert emulator.counters(2)["instructions"].get(p.INST_PING, 0) == 1
    assert emulator.counters(2)["instructions"].get(p.INST_READ, 0) == 1


def test_wrong_model_number_is_reported() -> None:
    with EmulatorProcess(ids=(1, 2), models={2: 18}) as emu:
        handler = sdk.PortHandler(emu.port)
        assert handler.openPort()
        try:
            assert PH.ping(handler, 1)[0] == 12
            assert PH.ping(handler, 2)[0] == 18
        finally:
            handler.closePort()


def test_read_write_range_and_angle_limit_errors(port: sdk.PortHandler,
                                                  emulator: EmulatorProcess) -> None:
    assert PH.write2ByteTxRx(port, 1, p.ADDR_CW_ANGLE_LIMIT, 400) == (sdk.COMM_SUCCESS, 0)
    assert PH.write2ByteTxRx(port, 1, p.ADDR_MOVING_SPEED, 321) == (sdk.COMM_SUCCESS, 0)
    assert PH.read2ByteTxRx(port, 1, p.ADDR_MOVING_SPEED) == (321, sdk.COMM_SUCCESS, 0)
    # read-only field, and a value above the field's range: range error, nothing written
    assert PH.write2ByteTxRx(port, 1, p.ADDR_PRESENT_POSITION, 5) == (sdk.COMM_SUCCESS,
                                                                      p.ERR_RANGE)
    assert PH.write2ByteTxRx(port, 1, p.ADDR_GOAL_POSITION, 1500) == (sdk.COMM_SUCCESS,
                                                                      p.ERR_RANGE)
    assert emulator.register(1, "goal_position") == 512
    # goal below the CW limit: angle-limit error, and the servo stops at the limit
    assert PH.write1ByteTxRx(port, 1, p.ADDR_TORQUE_ENABLE, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.write2ByteTxRx(port, 1, p.ADDR_GOAL_POSITION, 100) == (sdk.COMM_SUCCESS,
                                                                     p.ERR_ANGLE_LIMIT)
    time.sleep(0.4)
    assert PH.read2ByteTxRx(port, 1, p.ADDR_PRESENT_POSITION) == (400, sdk.COMM_SUCCESS, 0)


def test_status_return_level(port: sdk.PortHandler) -> None:
    # the write that lowers the level is itself answered under the new level: none
    assert PH.write1ByteTxRx(port, 3, p.ADDR_STATUS_RETURN_LEVEL, 1)[0] == sdk.COMM_RX_TIMEOUT
    assert PH.read1ByteTxRx(port, 3, p.ADDR_STATUS_RETURN_LEVEL) == (1, sdk.COMM_SUCCESS, 0)
    # level 1: READ answers, WRITE does not
    assert PH.write2ByteTxRx(port, 3, p.ADDR_MOVING_SPEED, 50)[0] == sdk.COMM_RX_TIMEOUT
    assert PH.read2ByteTxRx(port, 3, p.ADDR_MOVING_SPEED) == (50, sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxOnly(port, 3, p.ADDR_STATUS_RETURN_LEVEL, 0) == sdk.COMM_SUCCESS
    # level 0: only PING answers, so the SDK's ping (PING + READ) fails on the READ
    assert PH.read1ByteTxRx(port, 3, p.ADDR_ID)[1] == sdk.COMM_RX_TIMEOUT
    assert PH.ping(port, 3)[1] == sdk.COMM_RX_TIMEOUT
    assert PH.ping(port, 3)[0] == 0


def test_return_delay_time_delays_the_status_packet(port: sdk.PortHandler) -> None:
    def fastest_read_time() -> float:  # the minimum is immune to scheduling delays
        times = []
        for _ in range(20):
            t0 = time.perf_counter()
            assert PH.read1ByteTxRx(port, 1, p.ADDR_ID)[1] == sdk.COMM_SUCCESS
            times.append(time.perf_counter() - t0)
        return min(times)

    slow = fastest_read_time()  # factory value 250 = 500 us
    assert PH.write1ByteTxRx(port, 1, p.ADDR_RETURN_DELAY, 0)[1] == 0
    fast = fastest_read_time()
    assert slow - fast > 0.0004


def test_reg_write_waits_for_action(port: sdk.PortHandler, emulator: EmulatorProcess) -> None:
    assert PH.regWriteTxRx(port, 2, p.ADDR_MOVING_SPEED, 2, [0x10, 0x01]) == (
        sdk.COMM_SUCCESS, 0)
    assert emulator.register(2, "registered") == 1
    assert emulator.register(2, "moving_speed") == 0
    assert PH.action(port, sdk.BROADCAST_ID) == sdk.COMM_SUCCESS
    time.sleep(0.05)
    assert emulator.register(2, "moving_speed") == 0x110
    assert emulator.register(2, "registered") == 0
    # ACTION with nothing registered: instruction error
    assert PH.action(port, 2) == sdk.COMM_SUCCESS
    assert PH.ping(port, 2)[2] == 0
    port.clearPort()
    assert PH.txPacket(port, [0, 0, 2, 2, p.INST_ACTION, 0]) == sdk.COMM_SUCCESS
    port.setPacketTimeout(6)
    rx, comm = PH.rxPacket(port)
    assert comm == sdk.COMM_SUCCESS and rx[4] == p.ERR_INSTRUCTION


def test_bad_instruction_checksum_gets_checksum_error(port: sdk.PortHandler,
                                                       emulator: EmulatorProcess) -> None:
    packet = bytearray(p.build_packet(1, p.INST_WRITE, bytes([p.ADDR_LED, 1])))
    packet[-1] ^= 0xFF
    port.clearPort()
    port.writePort(bytes(packet))
    port.setPacketTimeout(6)
    rx, comm = PH.rxPacket(port)
    port.is_using = False
    assert comm == sdk.COMM_SUCCESS
    assert rx[4] == p.ERR_CHECKSUM
    assert emulator.register(1, "led") == 0
    assert emulator.get_stats().get("bad_checksum_in", 0) == 1


def test_sync_write_and_speed_limited_first_order_response(
        port: sdk.PortHandler, emulator: EmulatorProcess) -> None:
    for i in (1, 2):
        assert PH.write2ByteTxRx(port, i, p.ADDR_MOVING_SPEED, 100)[1] == 0
        assert PH.write1ByteTxRx(port, i, p.ADDR_TORQUE_ENABLE, 1)[1] == 0
    group = sdk.GroupSyncWrite(port, PH, p.ADDR_GOAL_POSITION, 2)
    assert group.addParam(1, [712 & 0xFF, 712 >> 8])
    assert group.addParam(2, [312 & 0xFF, 312 >> 8])
    t0 = time.monotonic()
    assert group.txPacket() == sdk.COMM_SUCCESS
    time.sleep(0.3)
    pos1, comm, err = PH.read2ByteTxRx(port, 1, p.ADDR_PRESENT_POSITION)
    elapsed = time.monotonic() - t0
    assert (comm, err) == (sdk.COMM_SUCCESS, 0)
    # Moving Speed 100 = 11.1 rpm = 227 ticks/s: rate-limited, not a jump
    vmax = p.speed_units_to_ticks_per_s(100)
    assert vmax == pytest.approx(227.2, abs=0.5)
    assert 20 < pos1 - 512 < vmax * elapsed + 2
    speed, _, _ = PH.read2ByteTxRx(port, 2, p.ADDR_PRESENT_SPEED)
    assert speed & p.DIRECTION_BIT  # moving CW (decreasing ticks)
    assert emulator.register(2, "moving") == 1
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and emulator.register(2, "present_position") != 312:
        time.sleep(0.02)
    assert emulator.register(1, "present_position") == 712
    assert emulator.register(2, "present_position") == 312
    assert emulator.register(2, "moving") == 0
    assert emulator.get_stats().get("sync_writes", 0) == 1
    assert emulator.counters(3)["goal_writes"] == 0  # not addressed


def test_dropped_and_corrupted_replies(port: sdk.PortHandler, emulator: EmulatorProcess) -> None:
    emulator.drop_replies(1, servo_id=2)
    emulator.corrupt_replies(1, servo_id=3)
    assert PH.read2ByteTxRx(port, 1, p.ADDR_PRESENT_POSITION)[1] == sdk.COMM_SUCCESS
    assert PH.read2ByteTxRx(port, 2, p.ADDR_PRESENT_POSITION)[1] == sdk.COMM_RX_TIMEOUT
    assert PH.read2ByteTxRx(port, 3, p.ADDR_PRESENT_POSITION)[1] == sdk.COMM_RX_CORRUPT
    for i in (1, 2, 3):  # one-shot faults: the next reads are clean
        assert PH.read2ByteTxRx(port, i, p.ADDR_PRESENT_POSITION) == (512, sdk.COMM_SUCCESS, 0)
    stats = emulator.get_stats()
    assert (stats["dropped"], stats["corrupted"]) == (1, 1)


def test_sdk_takes_a_late_status_packet_for_the_next_answer(
        port: sdk.PortHandler, emulator: EmulatorProcess) -> None:
    """dynamixel-sdk 4.1.0 quirk: readTxRx does not check the reply's LENGTH."""
    emulator.set_register(1, "present_position", 0x1234 & 0x3FF)  # low byte 0x34
    emulator.late_replies(1, servo_id=1)
    assert PH.read2ByteTxRx(port, 1, p.ADDR_PRESENT_POSITION)[1] == sdk.COMM_RX_TIMEOUT
    # the 2-byte answer arrives during the next READ (of the 1-byte ID) and is accepted
    value, comm, _ = PH.read1ByteTxRx(port, 1, p.ADDR_ID)
    assert (value, comm) == (0x34, sdk.COMM_SUCCESS)  # wrong data, reported as success


def test_bus_read_rejects_a_late_status_packet(emulator: EmulatorProcess) -> None:
    bus = DxlBus(emulator.port, 1_000_000)
    bus.open()
    try:
        emulator.late_replies(1, servo_id=1)
        assert bus.read(1, p.FEEDBACK_ADDR, p.FEEDBACK_LEN).comm == sdk.COMM_RX_TIMEOUT
        late = bus.read(1, p.ADDR_ID, 1)
        assert late.comm == COMM_RX_MISMATCH and late.data == b""
        assert "length" in bus.comm_text(late.comm)
        time.sleep(0.02)
        assert bus.read(1, p.ADDR_ID, 1).data == bytes([1])  # the stale packet was flushed
    finally:
        bus.close()


def test_overload_sets_error_bit_and_alarm_shutdown(port: sdk.PortHandler,
                                                    emulator: EmulatorProcess) -> None:
    assert PH.write1ByteTxRx(port, 1, p.ADDR_TORQUE_ENABLE, 1)[1] == 0
    emulator.inject_overload(1)
    _, comm, err = PH.read2ByteTxRx(port, 1, p.ADDR_PRESENT_POSITION)
    assert comm == sdk.COMM_SUCCESS and err == p.ERR_OVERLOAD
    assert PH.read2ByteTxRx(port, 1, p.ADDR_TORQUE_LIMIT)[0] == 0  # output to 0 %
    assert PH.write2ByteTxRx(port, 1, p.ADDR_GOAL_POSITION, 600)[1] == p.ERR_OVERLOAD
    time.sleep(0.2)
    assert emulator.register(1, "present_position") == 512  # no torque: no motion
    emulator.inject_overload(1, active=False)
    assert PH.write2ByteTxRx(port, 1, p.ADDR_TORQUE_LIMIT, 1023) == (sdk.COMM_SUCCESS, 0)
    time.sleep(0.3)
    assert emulator.register(1, "present_position") == 600  # recovered by the rewrite
    emulator.set_temperature(2, 80.0)
    emulator.set_voltage(3, 5.5)  # below Min Voltage Limit 6.0 V
    assert PH.ping(port, 2)[2] == p.ERR_OVERHEAT
    assert PH.ping(port, 3)[2] == p.ERR_VOLTAGE


def test_sdk_handler_stays_busy_after_io_exception(port: sdk.PortHandler,
                                                   emulator: EmulatorProcess) -> None:
    """dynamixel-sdk 4.1.0 quirk: an exception mid-transaction leaves is_using set."""
    assert PH.ping(port, 1)[1] == sdk.COMM_SUCCESS
    emulator.disconnect()
    # SerialException (an OSError) from a read, or termios.error from clearPort's tcflush
    with pytest.raises((OSError, termios.error)):
        PH.ping(port, 1)
    assert port.is_using
    assert PH.ping(port, 1)[1] == sdk.COMM_PORT_BUSY  # this handler is unusable now
    with pytest.raises(OSError):
        sdk.PortHandler(emulator.port).openPort()  # the device path is gone
    emulator.reconnect()
    assert PH.ping(port, 1)[1] == sdk.COMM_PORT_BUSY
    fresh = sdk.PortHandler(emulator.port)
    assert fresh.openPort()
    try:
        assert PH.ping(fresh, 1) == (12, sdk.COMM_SUCCESS, 0)
    finally:
        fresh.closePort()


def test_timed_disconnect_comes_back_by_itself(emulator: EmulatorProcess) -> None:
    emulator.disconnect(duration=0.2)
    assert not emulator.is_connected()
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and not emulator.is_connected():
        time.sleep(0.02)
    assert emulator.is_connected()
    handler = sdk.PortHandler(emulator.port)
    assert handler.openPort()
    try:
        assert PH.ping(handler, 3)[:2] == (12, sdk.COMM_SUCCESS)
    finally:
        handler.closePort()


def test_emulator_cli_serves_and_stops_on_sigterm(spawn, tmp_path) -> None:  # noqa: ANN001
    link = tmp_path / "ttyEMU"
    proc = spawn([sys.executable, "-m", "ccr_dynamixel_driver.emulator_cli", "--ids", "4", "5",
                  "--model-number", "18", "--link", str(link)], name="emulator_cli")
    proc.wait_for_output(str(link), timeout=10.0)
    handler = sdk.PortHandler(str(link))
    assert handler.openPort()
    try:
        assert PH.ping(handler, 5)[:2] == (18, sdk.COMM_SUCCESS)
        assert PH.ping(handler, 1)[1] == sdk.COMM_RX_TIMEOUT
    finally:
        handler.closePort()
    proc.send_signal_group(signal.SIGTERM)
    assert proc.wait(timeout=5.0) == 0
    assert not link.exists()


def test_in_process_emulator_serves_the_sdk() -> None:
    with AxBusEmulator(ids=(7, 8), models={8: 44}) as emu:
        handler = sdk.PortHandler(emu.port)
        assert handler.openPort()
        try:
            assert PH.ping(handler, 7)[:2] == (12, sdk.COMM_SUCCESS)
            assert PH.ping(handler, 8)[:2] == (44, sdk.COMM_SUCCESS)
            assert PH.write2ByteTxRx(handler, 7, p.ADDR_TORQUE_LIMIT, 99) == (
                sdk.COMM_SUCCESS, 0)
        finally:
            handler.closePort()
        assert emu.servos[7].get(p.ADDR_TORQUE_LIMIT) == 99
        assert emu.counters(7)["instructions"] == {p.INST_PING: 1, p.INST_READ: 1,
                                                   p.INST_WRITE: 1}
        assert emu.instructions()[0] == (7, p.INST_PING)


def test_slave_is_raw_for_a_client_that_sets_nothing(emulator: EmulatorProcess) -> None:
    """No echo, no line buffering: a plain open() of the port gets the status packet."""
    fd = os.open(emulator.port, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(fd, p.build_packet(2, p.INST_PING))
        got = b""
        deadline = time.monotonic() + 1.0
        while len(got) < 6 and time.monotonic() < deadline:
            if select.select([fd], [], [], 0.05)[0]:
                got += os.read(fd, 64)
        assert got == p.build_packet(2, 0)
        time.sleep(0.05)
        assert not select.select([fd], [], [], 0.0)[0]  # nothing else (no echo loop)
    finally:
        os.close(fd)


def test_packet_log_keeps_arrival_times_and_parameters(emulator: EmulatorProcess) -> None:
    bus = DxlBus(emulator.port, 1_000_000)
    bus.open()
    try:
        t0 = time.monotonic()
        assert bus.ping(1)[1].ok
        bus.sync_write_goals({1: 400, 3: 600})
        assert bus.read(2, p.ADDR_ID, 1).ok  # a round trip: the SYNC_WRITE was parsed first
        t1 = time.monotonic()
    finally:
        bus.close()
    log = emulator.packets(since=t0)
    assert [(i, inst) for _, i, inst, _ in log] == [
        (1, p.INST_PING), (1, p.INST_READ), (p.BROADCAST_ID, p.INST_SYNC_WRITE), (2, p.INST_READ)]
    times = [t for t, *_ in log]
    assert t0 <= times[0] and times == sorted(times) and times[-1] <= t1
    _, _, _, params = log[2]
    assert params == bytes([p.ADDR_GOAL_POSITION, 2, 1, *p.word_bytes(400), 3, *p.word_bytes(600)])
    assert emulator.packets(since=t1) == []
