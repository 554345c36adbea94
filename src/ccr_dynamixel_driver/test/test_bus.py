"""DxlBus, the SDK wrapper: handler replacement after an I/O exception, reads, sync write, and
a wait for a reply that sleeps instead of spinning."""

from __future__ import annotations

import time

import dynamixel_sdk as sdk
import pytest

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus import COMM_RX_TIMEOUT, COMM_SUCCESS, BusLostError, DxlBus
from ccr_dynamixel_driver.emulator_process import EmulatorProcess


def test_lost_handler_is_dropped_and_a_new_one_made(emulator: EmulatorProcess) -> None:
    created: list[sdk.PortHandler] = []

    def factory(name: str) -> sdk.PortHandler:
        handler = sdk.PortHandler(name)
        created.append(handler)
        return handler

    bus = DxlBus(emulator.port, 1_000_000, port_factory=factory)
    bus.open()
    try:
        assert bus.ping(1)[0] == 12
        emulator.disconnect()
        with pytest.raises(BusLostError):
            bus.read(1, p.ADDR_ID, 1)
        assert not bus.is_open  # the busy handler is not kept
        assert created[0].is_using  # ...and it would have answered COMM_PORT_BUSY forever
        with pytest.raises(BusLostError):
            bus.open()  # the device path is gone
        emulator.reconnect()
        bus.open()
        assert bus.is_open and bus.opens == 2
        assert len(created) == 3 and created[-1] is not created[0]
        assert bus.read(2, p.ADDR_ID, 1).data == bytes([2])
        bus.open()  # a reopen always goes through a new handler, the old one closed
        assert len(created) == 4 and not created[2].is_open and created[3].is_open
        assert bus.ping(3)[0] == 12
    finally:
        bus.close()


def test_reads_writes_and_one_sync_write(emulator: EmulatorProcess) -> None:
    bus = DxlBus(emulator.port, 1_000_000)
    bus.open()
    try:
        assert bus.write(3, p.ADDR_TORQUE_ENABLE, 1, 1).ok
        assert bus.read_value(3, p.ADDR_TORQUE_ENABLE, 1)[0] == 1
        assert bus.sync_write_goals({1: 400, 3: 600}) == COMM_SUCCESS
        assert bus.ping(2)[1].ok  # no reply to a SYNC_WRITE: a round trip orders it first
        assert emulator.register(1, "goal_position") == 400
        assert emulator.register(3, "goal_position") == 600
        assert emulator.register(2, "goal_position") == 512
        assert emulator.get_stats()["sync_writes"] == 1
        reply = bus.read(3, p.FEEDBACK_ADDR, p.FEEDBACK_LEN)
        assert reply.ok and len(reply.data) == 8 and reply.data[6] == 111  # 11.1 V
    finally:
        bus.close()
    assert not bus.is_open
    with pytest.raises(BusLostError, match="not open"):
        bus.ping(1)


def test_a_read_that_times_out_sleeps_on_the_port(emulator: EmulatorProcess) -> None:
    # id 9 is not on the bus: each READ waits the SDK's whole packet timeout for nothing.
    # The SDK's own handler spins through it (CPU time about the wall time, less only what
    # the machine's load preempts); the bus's handler sleeps in select()
    bus = DxlBus(emulator.port, 1_000_000)
    bus.open()
    try:
        window = (2 * sdk.port_handler.LATENCY_TIMER + 2) * 1e-3  # s, the SDK's packet timeout
        cpu0, wall0 = time.thread_time(), time.monotonic()
        for _ in range(5):
            assert bus.read(9, p.ADDR_ID, 1).comm == COMM_RX_TIMEOUT
        cpu, wall = time.thread_time() - cpu0, time.monotonic() - wall0
        assert wall >= 5 * window  # each one waited its timeout out
        print(f"\n5 timed-out reads: {1e3 * cpu:.1f} ms CPU in {1e3 * wall:.0f} ms")
        assert cpu < 0.1 * wall, (cpu, wall)
        # and the servos that are there still answer
        model, reply = bus.ping(1)
        assert reply.ok and model == p.AX12A_MODEL_NUMBER
        assert bus.read(2, p.ADDR_ID, 1).data == bytes([2])
    finally:
        bus.close()
