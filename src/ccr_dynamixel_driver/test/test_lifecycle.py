"""The driver's lifecycle, driven through its standard services, with the torque state read
back from the emulated servos at every transition (the emulator in its own process)."""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("rclpy")
pytest.importorskip("lifecycle_msgs.srv")

from ccr_common import topics  # noqa: E402
from ccr_common.lifecycle_client import LifecycleClient  # noqa: E402
from ccr_dynamixel_driver import protocol as p  # noqa: E402
from ccr_dynamixel_driver.emulator_process import EmulatorProcess  # noqa: E402
from ros_helpers import RosPeer  # noqa: E402

DRIVER_YAML = Path(__file__).resolve().parents[1] / "config" / "driver.yaml"
NODE = "/ccr_dynamixel_driver"
IDS = (1, 2, 3)
START_TIMEOUT = 20.0  # s: interpreter + rclpy start on a loaded machine


@pytest.fixture
def peer(ros_domain_id: int) -> Iterator[RosPeer]:
    side = RosPeer("lifecycle_test_side")
    yield side
    side.close()


@pytest.fixture
def lifecycle(peer: RosPeer) -> Iterator[LifecycleClient]:
    client = LifecycleClient(peer.node)
    yield client
    client.close()


@pytest.fixture
def start_driver(spawn: Callable[..., Any], tmp_path: Path) -> Callable[..., Any]:
    def _start(port: str) -> Any:
        doc = yaml.safe_load(DRIVER_YAML.read_text())
        doc["/**"]["ros__parameters"]["port"] = port
        path = tmp_path / "driver_params.yaml"
        path.write_text(yaml.safe_dump(doc))
        return spawn([sys.executable, "-m", "ccr_dynamixel_driver.node", "--ros-args",
                      "--params-file", str(path)], name="ccr_dynamixel_driver_node")
    return _start


def state(lc: LifecycleClient) -> str:
    return lc.state(NODE, timeout=START_TIMEOUT)


def change(lc: LifecycleClient, transition: str) -> bool:
    return lc.change(NODE, transition)


def torque(emu: EmulatorProcess) -> list[int]:
    return [emu.register(i, "torque_enable") for i in IDS]


def holds_port(pid: int, emu: EmulatorProcess) -> bool:
    """Whether process pid has the emulator's pty open (the port path is a link to it)."""
    tty = os.path.realpath(emu.port)
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            if os.readlink(fd) == tty:
                return True
        except OSError:
            continue
    return False


def test_transitions_switch_torque_in_every_servo(
        peer: RosPeer, lifecycle: LifecycleClient, start_driver: Callable[..., Any]) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import JointState

    peer.record(JointState, topics.MOTOR_STATES, "js")
    peer.record(DiagnosticArray, topics.DIAGNOSTICS, "diag")
    with EmulatorProcess(ids=IDS) as emu:
        node = start_driver(emu.port)
        assert state(lifecycle) == "unconfigured"
        assert torque(emu) == [0, 0, 0] and not holds_port(node.pid, emu)

        # configure: port open, every id pinged, torque off the only write, on /diagnostics
        assert change(lifecycle, "configure")
        assert state(lifecycle) == "inactive"
        assert holds_port(node.pid, emu)
        assert torque(emu) == [0, 0, 0]
        for i in IDS:
            counts = emu.counters(i)["instructions"]
            assert counts.get(p.INST_PING, 0) >= 1, (i, counts)
            assert counts.get(p.INST_WRITE, 0) == 1, (i, counts)

        def model_reported() -> bool:
            for arr in peer.got("diag"):
                values = {st.name: {kv.key: kv.value for kv in st.values} for st in arr.status}
                if all(values.get(f"/ccr_dynamixel_driver: u{i} (id {i})", {}).get(
                        "model_number") == str(p.AX12A_MODEL_NUMBER) for i in IDS):
                    return True
            return False
        peer.wait_for(model_reported, 10.0, "the servos' model numbers on /diagnostics")
        assert not peer.got("js"), "an inactive driver publishes no motor states"

        # activate: torque on in every servo, motor states flow
        assert change(lifecycle, "activate")
        assert state(lifecycle) == "active"
        assert torque(emu) == [1, 1, 1]
        peer.wait_for(lambda: len(peer.got("js")) >= 3, 10.0, "motor states while active")

        # deactivate: torque off, the port stays open, motor states stop
        assert change(lifecycle, "deactivate")
        assert state(lifecycle) == "inactive"
        assert torque(emu) == [0, 0, 0]
        assert holds_port(node.pid, emu)

        # activate again, then the emulated adapter vanishes for 1 s and a deactivate is
        # asked: the torque off cannot be confirmed at once (an ERROR), on_error retries it
        # until the port is back, then closes the port: unconfigured, torque off
        assert change(lifecycle, "activate")
        assert torque(emu) == [1, 1, 1]
        emu.disconnect(duration=1.0)
        assert not change(lifecycle, "deactivate")
        assert state(lifecycle) == "unconfigured"
        assert torque(emu) == [0, 0, 0]
        assert not holds_port(node.pid, emu)
        node.wait_for_output("torque off confirmed", 5.0)
        assert any(st.name == "/ccr_dynamixel_driver: bus" and st.level == DiagnosticStatus.ERROR
                   for arr in peer.got("diag") for st in arr.status)

        # and back: configure + activate work again; SIGINT runs the shutdown transition
        assert change(lifecycle, "configure") and change(lifecycle, "activate")
        assert torque(emu) == [1, 1, 1]
        node.send_signal_group(signal.SIGINT)
        assert node.wait(timeout=10.0) == 0, node.output()
        assert torque(emu) == [0, 0, 0]
        out = node.output()
        assert "SIGINT received" in out
        assert "torque off: {1: 'ok', 2: 'ok', 3: 'ok'}; port closed" in out
        assert "Traceback" not in out


def test_activate_that_fails_turns_torque_off(lifecycle: LifecycleClient,
                                              start_driver: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=IDS) as emu:
        node = start_driver(emu.port)
        assert state(lifecycle) == "unconfigured"
        assert change(lifecycle, "configure")
        emu.set_online(3, False)  # servo 3 stops answering after the check
        assert not change(lifecycle, "activate")
        # servo 3 cannot confirm a torque off: an error, handled by closing the port
        assert state(lifecycle) == "unconfigured"
        assert torque(emu)[:2] == [0, 0]
        assert not holds_port(node.pid, emu)
        node.wait_for_output("activate failed: servo id 3 \\(u3\\)", 5.0)
        emu.set_online(3, True)
        assert change(lifecycle, "configure") and change(lifecycle, "activate")
        assert torque(emu) == [1, 1, 1]
        # shutdown through the service from active: torque off, finalized, the process ends
        assert change(lifecycle, "shutdown")
        assert node.wait(timeout=10.0) == 0, node.output()
        assert torque(emu) == [0, 0, 0]


# the node's main() with a cycle that fails after a few good ones (a bug in a callback)
FAILING_CYCLE = """
import sys
from ccr_dynamixel_driver import bus_machine, node
good = bus_machine.TendonDriver.cycle
calls = [0]
def cycle(self, now=None):
    calls[0] += 1
    if calls[0] > 10:
        raise RuntimeError("injected failure in the timer callback")
    return good(self, now)
bus_machine.TendonDriver.cycle = cycle
sys.exit(node.main(["--autostart", "--ros-args", "--params-file", sys.argv[1]]))
"""


def test_an_exception_in_a_callback_turns_torque_off(spawn: Callable[..., Any],
                                                     tmp_path: Path) -> None:
    with EmulatorProcess(ids=IDS) as emu:
        doc = yaml.safe_load(DRIVER_YAML.read_text())
        doc["/**"]["ros__parameters"]["port"] = emu.port
        params = tmp_path / "driver_params.yaml"
        params.write_text(yaml.safe_dump(doc))
        node = spawn([sys.executable, "-c", FAILING_CYCLE, str(params)],
                     name="ccr_dynamixel_driver_node")
        node.wait_for_output(r"ready \(u1=id 1", START_TIMEOUT)
        assert node.wait(timeout=20.0) == 1, node.output()
        out = node.output()
        assert "RuntimeError: injected failure in the timer callback" in out
        assert "torque off: {1: 'ok', 2: 'ok', 3: 'ok'}; port closed" in out
        assert torque(emu) == [0, 0, 0]
