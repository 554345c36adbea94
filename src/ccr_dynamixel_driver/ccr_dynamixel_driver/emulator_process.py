"""The bus emulator in a child process, driven through a pipe.

dynamixel-sdk busy-waits for each status packet and gives up after about 34 ms. With the
emulator as a thread of the same interpreter, the SDK's spinning thread holds the GIL when
the OS preempts it, so on a loaded machine the emulator thread now and then cannot answer
in time. In its own process the emulator only needs a CPU, as a real servo needs none of
the host's. EmulatorProcess offers AxBusEmulator's control calls (fault injection,
register access, counters) with plain-data results.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import multiprocessing.connection as mpc
import signal
from collections.abc import Iterable
from typing import Any, Self

from ccr_dynamixel_driver import protocol as p

_START_TIMEOUT = 20.0  # s; a spawned interpreter on a loaded machine
_CALL_TIMEOUT = 10.0


def _child(conn: mpc.Connection, kwargs: dict[str, Any]) -> None:
    from ccr_dynamixel_driver.emulator import AxBusEmulator

    # a stop signal to the process group is the parent's to handle: it closes this child
    # once it is done with it (and EOF on the pipe ends the child if the parent dies)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)

    emu = AxBusEmulator(**kwargs)
    emu.start()
    conn.send(("ready", emu.port))
    try:
        while True:
            try:
                msg = conn.recv()
            except EOFError:  # parent gone
                break
            if msg is None:
                break
            name, args, kw = msg
            try:
                conn.send(("ok", getattr(emu, name)(*args, **kw)))
            except Exception as exc:  # noqa: BLE001 - reported to the caller
                conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        emu.close()
        conn.close()


class EmulatorProcess:
    """AxBusEmulator in a spawned child process; use as a context manager."""

    def __init__(
        self,
        ids: Iterable[int] = (1, 2, 3),
        model_number: int = p.AX12A_MODEL_NUMBER,
        models: dict[int, int] | None = None,
        link_path: str | None = None,
        positions: dict[int, int] | None = None,
        time_constant: float | None = None,
        seed: int | None = None,
    ) -> None:
        kwargs: dict[str, Any] = {"ids": list(ids), "model_number": model_number,
                                  "models": models, "link_path": link_path,
                                  "positions": positions, "seed": seed}
        if time_constant is not None:
            kwargs["time_constant"] = time_constant
        self._kwargs = kwargs
        self._conn: mpc.Connection | None = None
        self._proc: Any = None
        self.port = ""

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        ctx = mp.get_context("spawn")  # never fork a process that may run rclpy threads
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_child, args=(child, self._kwargs), daemon=True,
                                 name="ax-bus-emulator")
        self._proc.start()
        child.close()
        self._conn = parent
        if not parent.poll(_START_TIMEOUT):
            self.close()
            raise TimeoutError(f"emulator process not ready within {_START_TIMEOUT} s")
        tag, port = parent.recv()
        assert tag == "ready"
        self.port = port

    def close(self) -> None:
        if self._conn is not None:
            try:
                self._conn.send(None)
            except (OSError, ValueError):
                pass
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            self._proc.join(timeout=5.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(timeout=5.0)
            self._proc = None

    @property
    def pid(self) -> int | None:
        """The child process's id while it runs."""
        return None if self._proc is None else self._proc.pid

    def _call(self, name: str, *args: Any, **kw: Any) -> Any:
        if self._conn is None:
            raise RuntimeError("emulator process not running")
        self._conn.send((name, args, kw))
        if not self._conn.poll(_CALL_TIMEOUT):
            raise TimeoutError(f"emulator process did not answer {name} in {_CALL_TIMEOUT} s")
        tag, value = self._conn.recv()
        if tag == "error":
            raise RuntimeError(f"emulator {name}: {value}")
        return value

    # the control API of AxBusEmulator
    def disconnect(self, duration: float | None = None) -> None:
        self._call("disconnect", duration)

    def reconnect(self) -> None:
        self._call("reconnect")

    def is_connected(self) -> bool:
        return bool(self._call("is_connected"))

    def drop_replies(self, count: int = 1, servo_id: int | None = None) -> None:
        self._call("drop_replies", count, servo_id)

    def late_replies(self, count: int = 1, servo_id: int | None = None) -> None:
        self._call("late_replies", count, servo_id)

    def corrupt_replies(self, count: int = 1, servo_id: int | None = None) -> None:
        self._call("corrupt_replies", count, servo_id)

    def set_fault_rates(self, drop: float | None = None, corrupt: float | None = None) -> None:
        self._call("set_fault_rates", drop, corrupt)

    def set_online(self, servo_id: int, online: bool) -> None:
        self._call("set_online", servo_id, online)

    def inject_overload(self, servo_id: int, active: bool = True) -> None:
        self._call("inject_overload", servo_id, active)

    def set_temperature(self, servo_id: int, celsius: float) -> None:
        self._call("set_temperature", servo_id, celsius)

    def set_voltage(self, servo_id: int, volts: float) -> None:
        self._call("set_voltage", servo_id, volts)

    def set_load(self, servo_id: int, fraction: float) -> None:
        self._call("set_load", servo_id, fraction)

    def register(self, servo_id: int, name: str) -> int:
        return int(self._call("register", servo_id, name))

    def set_register(self, servo_id: int, name: str, value: int) -> None:
        self._call("set_register", servo_id, name, value)

    def get_stats(self) -> dict[str, int]:
        return dict(self._call("get_stats"))

    def counters(self, servo_id: int) -> dict[str, Any]:
        return dict(self._call("counters", servo_id))

    def snapshot(self) -> dict[int, dict[str, float | int]]:
        return dict(self._call("snapshot"))

    def instructions(self) -> list[tuple[int, int]]:
        return [tuple(x) for x in self._call("instructions")]

    def packets(self, since: float = -math.inf) -> list[tuple[float, int, int, bytes]]:
        return [tuple(x) for x in self._call("packets", since)]
