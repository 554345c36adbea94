"""ccr_dynamixel_driver_node as a subprocess on the emulated bus (emulator in this process).

The node gets the package's driver.yaml with only ``port`` replaced, so these tests also
check that file. The test side talks ROS through its own rclpy context (conftest's RosSide).
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("ccr_msgs.msg")

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402

from ccr_dynamixel_driver import protocol as p  # noqa: E402
from ccr_dynamixel_driver.emulator_process import EmulatorProcess  # noqa: E402

NAMES = ["u1", "u2", "u3"]
RADIUS = 0.005  # driver.yaml: shaft_diameter 0.01 m
START_TIMEOUT = 20.0  # s: interpreter + rclpy start + handshake on a loaded machine


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_node_drives_servos_and_turns_torque_off_on_signal(
        ros: Any, start_node: Callable[..., Any], sig: int) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        node = start_node(emu.port)
        node.wait_for_output(r"ready \(u1=id 1, u2=id 2, u3=id 3\)", START_TIMEOUT)
        assert [emu.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]
        assert [emu.register(i, "return_delay") for i in (1, 2, 3)] == [0, 0, 0]
        displacement = [0.001, -0.002, 0.0]
        expected = [round(s / RADIUS / p.RAD_PER_TICK) * p.RAD_PER_TICK for s in displacement]
        ros.wait_angles(expected, displacement)
        assert [emu.register(i, "goal_position") for i in (1, 2, 3)] == [512 + 39, 512 - 78,
                                                                         512]
        js = ros.states[-1]
        assert list(js.name) == NAMES and len(js.velocity) == 3 and len(js.effort) == 3
        # (one cycle's missed reply is a WARN for that servo, so look for an all-OK report)
        ros.spin_until(lambda: any(
            all(ros.servo_status(a, t) is not None and ros.servo_status(a, t).level ==
                DiagnosticStatus.OK for t in NAMES) for a in ros.diags[-5:]),
            5.0, "diagnostics with every servo OK")
        node.send_signal_group(sig)
        assert node.wait(timeout=10.0) == 0, node.output()
        assert [emu.register(i, "torque_enable") for i in (1, 2, 3)] == [0, 0, 0]
        out = node.output()
        assert f"{signal.Signals(sig).name} received" in out
        assert "torque off: {1: 'ok', 2: 'ok', 3: 'ok'}; port closed" in out


def test_node_holds_position_when_commands_stop(ros: Any,
                                                start_node: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        node = start_node(emu.port, command_timeout=0.3)
        node.wait_for_output("ready", START_TIMEOUT)
        ros.wait_angles([0.2 - 0.2 % p.RAD_PER_TICK, 0.0, 0.0], [0.001, 0.0, 0.0])
        ros.spin_until(lambda: any(st.name.endswith(": bus") and st.level == DiagnosticStatus.WARN
                                   and "holding" in st.message
                                   for a in ros.diags[-3:] for st in a.status),
                       5.0, "bus status 'holding position'")
        assert emu.register(1, "goal_position") == 512 + 39


def test_node_refuses_wrong_model(start_node: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=(1, 2, 3), models={3: 18}) as emu:
        node = start_node(emu.port)
        assert node.wait(timeout=START_TIMEOUT) == 1
        out = node.output()
        assert "refusing to start" in out and "servo id 3 (u3) reports model number 18" in out
        assert all(emu.counters(i)["instructions"].get(p.INST_WRITE, 0) == 0 for i in (1, 2, 3))


def test_node_bad_parameter_named(start_node: Callable[..., Any]) -> None:
    node = start_node("/nonexistent/tty", directions=[1, 2, 1])
    assert node.wait(timeout=START_TIMEOUT) == 2  # a bad configuration, as every node
    assert "parameter 'directions'" in node.output()


def test_node_refuses_missing_port(start_node: Callable[..., Any], tmp_path: Path) -> None:
    node = start_node(str(tmp_path / "no_such_tty"))
    assert node.wait(timeout=START_TIMEOUT) == 1
    out = node.output()
    assert "refusing to start: could not open" in out and "Traceback" not in out


def test_node_reports_overload_and_stops_commanding_servo(
        ros: Any, start_node: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        node = start_node(emu.port)
        node.wait_for_output("ready", START_TIMEOUT)
        ros.wait_angles([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        emu.inject_overload(2)

        def u2_error() -> bool:
            for arr in ros.diags:
                st = ros.servo_status(arr, "u2")
                if st is not None and st.level == DiagnosticStatus.ERROR:
                    return "overload" in st.message
            return False

        ros.spin_until(u2_error, 5.0, "u2 overload in /diagnostics",
                       every=lambda: ros.command([0.0, 0.0, 0.0]))
        writes = emu.counters(2)["goal_writes"]
        target = round(0.001 / RADIUS / p.RAD_PER_TICK) * p.RAD_PER_TICK
        ros.wait_angles([target, 0.0, target], [0.001, 0.001, 0.001])
        assert emu.register(2, "goal_position") == 512
        assert emu.counters(2)["goal_writes"] == writes
        values = {kv.key: kv.value for kv in ros.servo_status(ros.diags[-1], "u2").values}
        assert values["alarms"] == "overload" and values["faulted"] == "True"


def test_node_reconnects_after_disconnect(ros: Any,
                                          start_node: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        node = start_node(emu.port)
        node.wait_for_output("ready", START_TIMEOUT)
        ros.wait_angles([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        emu.disconnect(duration=0.8)

        def bus_level(level: bytes, text: str) -> Callable[[], bool]:
            def check() -> bool:
                return bool(ros.diags) and any(
                    st.name.endswith(": bus") and st.level == level and text in st.message
                    for st in ros.diags[-1].status)
            return check

        ros.spin_until(bus_level(DiagnosticStatus.ERROR, "reconnecting"), 5.0,
                       "bus ERROR reconnecting")
        node.wait_for_output("back; every id answered; resuming", 10.0)
        target = round(0.001 / RADIUS / p.RAD_PER_TICK) * p.RAD_PER_TICK
        ros.wait_angles([target, target, target], [0.001, 0.001, 0.001])
        assert "Traceback" not in node.output()
