"""Fixtures of the driver tests: an AX-12A bus emulator on a pty and a driver on it.

The emulator runs in its own process (EmulatorProcess): sharing this interpreter with the
SDK's busy-wait makes replies miss the SDK's reply window on a loaded machine.

The SDK's reply window is 2 * port_handler.LATENCY_TIMER + 2 ms (34 ms by default): its
LATENCY_TIMER stands for a USB adapter's latency setting. A pty has no such latency, but a
test machine shared with other jobs has scheduling delays of that order, so these tests
give the (real, unmodified) SDK a 102 ms window. The node subprocesses keep the default.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from typing import Any

import dynamixel_sdk.port_handler as sdk_port_handler
import pytest

from ccr_dynamixel_driver.bus_machine import TendonDriver
from ccr_dynamixel_driver.config import DriverConfig
from ccr_dynamixel_driver.emulator_process import EmulatorProcess

IDS = (1, 2, 3)


TEST_LATENCY_TIMER_MS = 50


@pytest.fixture(autouse=True)
def _sdk_reply_window(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sdk_port_handler, "LATENCY_TIMER", TEST_LATENCY_TIMER_MS)


@pytest.fixture(autouse=True)
def _quick_thread_switches() -> Iterator[None]:
    # for the tests that do run AxBusEmulator as a thread beside the busy-waiting SDK:
    # the default 5 ms GIL switch interval would delay every status packet
    old = sys.getswitchinterval()
    sys.setswitchinterval(0.0002)
    yield
    sys.setswitchinterval(old)


@pytest.fixture
def emulator() -> Iterator[EmulatorProcess]:
    with EmulatorProcess(ids=IDS) as emu:
        yield emu


def config_for(port: str, /, **overrides: Any) -> DriverConfig:
    values: dict[str, Any] = {
        "port": port,
        "ids": list(IDS),
        "tendons": ["u1", "u2", "u3"],
        "directions": [1, -1, 1],
        "zero_ticks": [512, 500, 530],
        "min_ticks": [300, 300, 300],
        "max_ticks": [700, 700, 700],
        "shaft_diameter": 0.01,
        "rate": 25.0,
        "command_timeout": 0.25,
        "moving_speed": 0,
        "torque_limit": 600,
        "return_delay": 0,
    }
    values.update(overrides)
    return DriverConfig.from_mapping(values)


@pytest.fixture
def make_config() -> Callable[..., DriverConfig]:
    return config_for


@pytest.fixture
def make_driver(emulator: EmulatorProcess) -> Iterator[Callable[..., TendonDriver]]:
    made: list[TendonDriver] = []

    def _make(start: bool = True, **overrides: Any) -> TendonDriver:
        drv = TendonDriver(config_for(emulator.port, **overrides), reconnect_initial=0.01,
                           reconnect_max=0.05)
        made.append(drv)
        if start:
            drv.start()
        return drv

    yield _make
    for drv in made:
        drv.shutdown()


@pytest.fixture
def driver(make_driver: Callable[..., TendonDriver]) -> TendonDriver:
    return make_driver()
