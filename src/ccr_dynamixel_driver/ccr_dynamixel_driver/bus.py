"""The SDK side: one Protocol 1.0 bus through dynamixel-sdk's PortHandler/PacketHandler.

Known behaviour of dynamixel-sdk 4.1.0 that shapes this module (docs/hardware.md):

- When the serial device raises (pyserial's SerialException, an OSError, or termios.error)
  inside a transaction, the PortHandler's ``is_using`` flag is never cleared, so every later
  call on that handler returns COMM_PORT_BUSY. A lost handler is therefore dropped and a
  NEW PortHandler is made for the reopen.
- Protocol 1.0 has no sync read and AX servos do not implement BULK_READ; GroupBulkRead is
  not used. Each servo is read with its own READ.
- The SDK busy-waits for replies (PacketHandler.rxPacket loops on a non-blocking readPort);
  the bus hands it a BlockingPortHandler (blocking_port.py), which sleeps on the port's file
  descriptor instead. A missing reply still costs its packet timeout (about 34 ms: twice the
  16 ms latency-timer constant plus 2 ms plus the bytes' wire time), slept, not spun.
- Protocol 1.0 ``ping`` is two transactions: PING, then READ of the model number.
- ``readTxRx`` never checks the status packet's LENGTH against the requested length, and
  Protocol 1.0 status packets do not echo the instruction: a late status packet of an
  earlier instruction is taken as the answer (its checksum byte becomes data). ``read``
  here checks LENGTH and reports a mismatch as COMM_RX_MISMATCH.

Every SDK call goes through ``_guard``, which turns the I/O exceptions into BusLostError and
marks the handler dead. Only one thread may use a DxlBus.
"""

from __future__ import annotations

import os
import termios
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import dynamixel_sdk as sdk

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.blocking_port import BlockingPortHandler

T = TypeVar("T")

COMM_SUCCESS = sdk.COMM_SUCCESS
COMM_RX_TIMEOUT = sdk.COMM_RX_TIMEOUT
COMM_RX_CORRUPT = sdk.COMM_RX_CORRUPT
COMM_PORT_BUSY = sdk.COMM_PORT_BUSY
#: Ours, not the SDK's: a status packet whose LENGTH does not fit the READ it answers.
COMM_RX_MISMATCH = -3100

#: Exceptions that mean "the serial device is gone or broken" (SerialException is an OSError).
IO_EXCEPTIONS: tuple[type[BaseException], ...] = (OSError, termios.error)


class BusLostError(Exception):
    """The serial port raised; the handler is dead and must be replaced."""


@dataclass(frozen=True)
class Reply:
    """Outcome of one transaction: SDK comm result, status error byte and data."""

    comm: int
    error: int = 0
    data: bytes = b""

    @property
    def ok(self) -> bool:
        return self.comm == COMM_SUCCESS


class DxlBus:
    """A Protocol 1.0 bus on one serial port, through the real dynamixel-sdk."""

    def __init__(
        self,
        port: str,
        baud_rate: int,
        port_factory: Callable[[str], Any] = BlockingPortHandler,
    ) -> None:
        self.port_name = port
        self.baud_rate = baud_rate
        self._port_factory = port_factory
        self._packet = sdk.PacketHandler(1.0)
        self._port: Any | None = None
        self.opens = 0

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def comm_text(self, comm: int) -> str:
        if comm == COMM_RX_MISMATCH:
            return "[TxRxResult] Status packet length does not match the request!"
        return self._packet.getTxRxResult(comm)

    def open(self) -> None:
        """Open the port with a NEW PortHandler (never reuse one that has raised)."""
        self.close()
        handler = self._port_factory(self.port_name)
        try:
            if not handler.openPort():
                raise BusLostError(f"could not open {self.port_name}")
            if not handler.setBaudRate(self.baud_rate):
                raise BusLostError(f"{self.port_name}: baud rate {self.baud_rate} refused")
        except IO_EXCEPTIONS as exc:
            _close_quietly(handler)
            raise BusLostError(f"could not open {self.port_name}: {exc}") from exc
        except BusLostError:
            _close_quietly(handler)
            raise
        self._port = handler
        self.opens += 1

    def close(self) -> None:
        handler, self._port = self._port, None
        if handler is not None:
            _close_quietly(handler)

    def _guard(self, call: Callable[[Any], T]) -> T:
        if self._port is None:
            raise BusLostError(f"{self.port_name} is not open")
        try:
            return call(self._port)
        except IO_EXCEPTIONS as exc:
            # The SDK leaves is_using set after an exception: this handler is done for.
            self.close()
            raise BusLostError(f"{self.port_name}: {exc}") from exc

    # --- transactions ---------------------------------------------------------------
    def ping(self, servo_id: int) -> tuple[int, Reply]:
        """(model number, reply). The SDK's Protocol 1.0 ping reads address 0 after PING."""
        model, comm, error = self._guard(lambda port: self._packet.ping(port, servo_id))
        return int(model), Reply(comm, error)

    def read(self, servo_id: int, address: int, length: int) -> Reply:
        """READ with the reply's LENGTH checked (readTxRx does not; see module doc)."""
        tx = [0xFF, 0xFF, servo_id, 4, p.INST_READ, address, length, 0]
        rx, comm, error = self._guard(lambda port: self._packet.txRxPacket(port, tx))
        if comm != COMM_SUCCESS:
            return Reply(comm, error)
        if len(rx) != length + 6 or rx[3] != length + 2:
            return Reply(COMM_RX_MISMATCH, error)
        return Reply(comm, error, bytes(rx[5 : 5 + length]))

    def read_value(self, servo_id: int, address: int, size: int) -> tuple[int, Reply]:
        reply = self.read(servo_id, address, size)
        return int.from_bytes(reply.data, "little") if reply.ok else 0, reply

    def write(self, servo_id: int, address: int, value: int, size: int) -> Reply:
        data = list(int(value).to_bytes(size, "little"))
        comm, error = self._guard(
            lambda port: self._packet.writeTxRx(port, servo_id, address, size, data))
        return Reply(comm, error)

    def write_no_reply(self, servo_id: int, address: int, value: int, size: int) -> int:
        data = list(int(value).to_bytes(size, "little"))
        return self._guard(
            lambda port: self._packet.writeTxOnly(port, servo_id, address, size, data))

    def sync_write_goals(self, goals: Mapping[int, int]) -> int:
        """One SYNC_WRITE of Goal Position (2 bytes) for the given servos; no reply exists."""
        if not goals:
            return COMM_SUCCESS

        def send(port: Any) -> int:
            group = sdk.GroupSyncWrite(port, self._packet, p.ADDR_GOAL_POSITION, 2)
            for servo_id, ticks in goals.items():
                if not group.addParam(servo_id, list(p.word_bytes(int(ticks)))):
                    raise ValueError(f"servo {servo_id}: goal {ticks} not accepted")
            return group.txPacket()

        return self._guard(send)


def _close_quietly(handler: Any) -> None:
    try:
        if getattr(handler, "ser", None) is not None:
            handler.closePort()
    except IO_EXCEPTIONS:
        pass


def usb_latency_timer_ms(port: str) -> int | None:
    """The USB-serial latency timer of port (ms), or None if it is not a usb-serial device.

    FTDI adapters hold received bytes for up to this long (default 16 ms) before handing
    them to the host; every READ of the cycle waits for it, so it must be 1 ms on the rig
    (echo 1 > /sys/bus/usb-serial/devices/ttyUSB0/latency_timer).
    """
    name = os.path.basename(os.path.realpath(port))
    path = f"/sys/bus/usb-serial/devices/{name}/latency_timer"
    try:
        with open(path, encoding="ascii") as fh:
            return int(fh.read().strip())
    except (OSError, ValueError):
        return None
