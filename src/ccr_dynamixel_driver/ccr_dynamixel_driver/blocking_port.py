"""A dynamixel-sdk PortHandler that sleeps on the serial port instead of spinning.

The SDK 4.1.0 waits for a status packet in PacketHandler.rxPacket by calling
``PortHandler.readPort`` (a non-blocking read: pyserial with ``timeout=0``) and
``isPacketTimeout`` in a tight loop, so a driver burns a whole core for as long as a reply
takes, and for the full packet timeout when a servo does not answer. At real-time priority
that loop starves whatever else must run on the core (the bus emulator answering it, the
capture software on a lab PC) and the driver waits for a reply that cannot come.

BlockingPortHandler keeps the SDK's packet parsing and timeouts and changes only how it
waits: when no byte is there, ``readPort`` blocks in select() on the port's file descriptor
for at most the rest of the packet timeout, and returns as soon as a byte arrives. The packet
timeout is measured on the monotonic clock (the SDK uses the wall clock, which a time sync
can step).
"""

from __future__ import annotations

import select
import time

import dynamixel_sdk as sdk


class BlockingPortHandler(sdk.PortHandler):
    """sdk.PortHandler whose reads wait on the file descriptor, bounded by the packet timeout."""

    def readPort(self, length: int) -> bytes:  # noqa: N802 - the SDK's name
        if length <= 0:
            return b""  # the parser asks for nothing more: no reason to wait
        data = self.ser.read(length)  # what is there already (timeout=0: never waits)
        if data:
            return data
        remaining_ms = self.packet_timeout - self.getTimeSinceStart()
        if remaining_ms > 0.0:
            # readable on a byte, on a hang-up (then the read raises) or never: the timeout
            select.select([self.ser.fileno()], [], [], remaining_ms / 1000.0)
            data = self.ser.read(length)
        return data

    def getCurrentTime(self) -> float:  # noqa: N802 - the SDK's name
        """Milliseconds on the monotonic clock."""
        return time.monotonic_ns() / 1e6
