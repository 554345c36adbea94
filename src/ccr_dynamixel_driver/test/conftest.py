"""Fixtures of the driver tests: an AX-12A bus emulator on a pty and a driver on it, and for
the node tests the node as a subprocess (``start_node``) with a ROS side beside it (``ros``).

The emulator runs in its own process (EmulatorProcess): sharing this interpreter with the
SDK's busy-wait makes replies miss the SDK's reply window on a loaded machine.

The SDK's reply window is 2 * port_handler.LATENCY_TIMER + 2 ms (34 ms by default): its
LATENCY_TIMER stands for a USB adapter's latency setting. A pty has no such latency, but a
test machine shared with other jobs has scheduling delays of that order, so these tests
give the (real, unmodified) SDK a 102 ms window. The node subprocesses keep the default.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import dynamixel_sdk.port_handler as sdk_port_handler
import pytest
import yaml

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus_machine import TendonDriver
from ccr_dynamixel_driver.config import DriverConfig
from ccr_dynamixel_driver.emulator_process import EmulatorProcess

IDS = (1, 2, 3)
DRIVER_YAML = Path(__file__).resolve().parents[1] / "config" / "driver.yaml"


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


class RosSide:
    """The test's side of a node test: publishes tendon commands, records the driver's
    outputs (motor states, /diagnostics, command_applied), spun by the test's own waits."""

    NAMES = ("u1", "u2", "u3")
    RADIUS = 0.005  # driver.yaml: shaft_diameter 0.01 m
    START_TIMEOUT = 20.0  # s: interpreter + rclpy start + handshake on a loaded machine

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from ccr_common import topics
        from ccr_msgs.msg import CommandApplied, TendonCommand

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("driver_test_side", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.node.create_publisher(TendonCommand, "/" + topics.TENDON_COMMAND, qos)
        self.states: list[Any] = []
        self.diags: list[Any] = []
        self.applied: list[Any] = []
        self.node.create_subscription(JointState, "/" + topics.MOTOR_STATES, self.states.append,
                                      10)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diags.append, 10)
        self.node.create_subscription(CommandApplied, "/" + topics.COMMAND_APPLIED,
                                      self.applied.append, qos)

    def command(self, displacement: list[float], stamp_ns: int | None = None) -> Any:
        """Publish a command stamped ``stamp_ns`` (default: now on this side's clock)."""
        from ccr_common import stamps
        from ccr_msgs.msg import TendonCommand

        msg = TendonCommand()
        if stamp_ns is None:
            stamp_ns = self.node.get_clock().now().nanoseconds
        msg.header.stamp = stamps.from_ns(stamp_ns)
        msg.names = list(self.NAMES)
        msg.displacement = displacement
        msg.tension = [0.0] * len(displacement)
        msg.saturated = [False] * len(displacement)
        self.pub.publish(msg)
        return msg

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str,
                   every: Callable[[], None] | None = None) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
            if every is not None:
                every()
            self.executor.spin_once(timeout_sec=0.04)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.04, max(0.0, end - time.monotonic())))

    def wait_angles(self, expected: list[float], displacement: list[float]) -> None:
        """Command ``displacement`` until the motor states read ``expected`` (rad)."""
        tol = 1.5 * p.RAD_PER_TICK

        def done() -> bool:
            if not self.states:
                return False
            pos = list(self.states[-1].position)
            return all(abs(a - b) <= tol for a, b in zip(pos, expected, strict=True))

        self.spin_until(done, 10.0, f"motor_states at {expected}",
                        every=lambda: self.command(displacement))

    def servo_status(self, arr: Any, tendon: str) -> Any | None:
        for st in arr.status:
            if st.name.endswith(f": {tendon} (id {self.NAMES.index(tendon) + 1})"):
                return st
        return None

    def bus_statuses(self, since: int = 0) -> list[Any]:
        """The driver's bus statuses in the diagnostics recorded from index ``since`` on."""
        return [st for arr in self.diags[since:] for st in arr.status
                if st.name.endswith(": bus")]

    def bus_values(self) -> dict[str, str]:
        """Key-values of the newest bus status ({} before the first)."""
        found = self.bus_statuses()
        return {kv.key: kv.value for kv in found[-1].values} if found else {}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros(ros_domain_id: int) -> Iterator[RosSide]:
    side = RosSide()
    yield side
    side.close()


@pytest.fixture
def start_node(spawn: Callable[..., Any], tmp_path: Path) -> Callable[..., Any]:
    """``start_node(port, prelude="", **parameters)``: the node with --autostart (configure +
    activate at start-up; test_lifecycle.py drives the transitions through the lifecycle
    services) on the shipped driver.yaml with ``parameters`` replaced; ``prelude``: Python run
    in the node's process before the node starts (e.g. its scheduling)."""
    def _start(port: str, prelude: str = "", **overrides: Any) -> Any:
        doc = yaml.safe_load(DRIVER_YAML.read_text())
        params = doc["/**"]["ros__parameters"]
        params["port"] = port
        params.update(overrides)
        path = tmp_path / "driver_params.yaml"
        path.write_text(yaml.safe_dump(doc))
        args = ["--autostart", "--ros-args", "--params-file", str(path)]
        if not prelude:
            return spawn([sys.executable, "-m", "ccr_dynamixel_driver.node", *args],
                         name="ccr_dynamixel_driver_node")
        script = (f"import sys\n{prelude}\nfrom ccr_dynamixel_driver import node\n"
                  f"sys.exit(node.main({args!r}))\n")
        return spawn([sys.executable, "-c", script], name="ccr_dynamixel_driver_node")

    return _start
