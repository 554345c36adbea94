"""Who may command the servos: a second publisher on the command topic is a fault. The node is a
subprocess on the shipped driver.yaml; the controller is the test's ROS side, the intruder a
plain rclpy node of its own (its own context: another participant, as a laptop would be).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("ccr_msgs.msg")

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from ccr_common import topics  # noqa: E402
from ccr_dynamixel_driver import protocol as p  # noqa: E402
from ccr_dynamixel_driver.emulator_process import EmulatorProcess  # noqa: E402
from ccr_msgs.msg import TendonCommand  # noqa: E402

#: the driver names both publishers within this of the intruder's match (the issue's bound)
NAMED_WITHIN = 1.0
INTRUDER = "/lab/laptop_controller"


class Intruder:
    """A second controller: a plain node publishing TendonCommand."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("laptop_controller", namespace="/lab",
                                      context=self.context)
        self.pub = self.node.create_publisher(
            TendonCommand, "/" + topics.TENDON_COMMAND,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def command(self, displacement: list[float]) -> None:
        msg = TendonCommand(names=["u1", "u2", "u3"], displacement=displacement)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)

    def close(self) -> None:
        if self.context.ok():
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)


@pytest.fixture
def intruder(ros: Any) -> Any:
    made: list[Intruder] = []

    def _make() -> Intruder:
        made.append(Intruder())
        return made[-1]

    yield _make
    for i in made:
        i.close()


def test_second_publisher_is_a_fault_named_held_and_cleared(
        ros: Any, start_node: Callable[..., Any], intruder: Callable[[], Intruder]) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        node = start_node(emu.port)
        node.wait_for_output(r"ready \(u1=id 1, u2=id 2, u3=id 3\)", ros.START_TIMEOUT)
        ros.wait_angles([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        ros.spin_until(lambda: ros.bus_values().get("holding") == "False", 5.0, "commanding",
                       every=lambda: ros.command([0.0, 0.0, 0.0]))

        def goals() -> list[int]:
            return [emu.register(i, "goal_position") for i in (1, 2, 3)]

        bad = intruder()
        ros.spin_until(lambda: bad.pub.get_subscription_count() == 1, 10.0,
                       "the driver matching the intruder",
                       every=lambda: ros.command([0.0, 0.0, 0.0]))
        t_match = time.monotonic()
        mark = len(ros.diags)
        fault = (f"more than one publisher on /{topics.TENDON_COMMAND}: /driver_test_side, "
                 f"{INTRUDER}; applying no command until one is left")

        def named() -> bool:
            return any(st.level == DiagnosticStatus.ERROR and st.message.startswith(fault)
                       for st in ros.bus_statuses(mark))

        # both controllers command something else meanwhile: nothing of it reaches a servo
        ros.spin_until(named, 5.0, "the fault named on /diagnostics",
                       every=lambda: (ros.command([0.001, 0.0, 0.0]),
                                      bad.command([0.0, 0.002, 0.0])))
        took = time.monotonic() - t_match
        print(f"\nboth publishers named {took:.2f} s after the intruder matched")
        assert took <= NAMED_WITHIN
        ros.spin_for(0.5)
        for _ in range(10):
            ros.command([0.001, 0.0, 0.0])
            bad.command([0.0, 0.002, 0.0])
            ros.spin_for(0.04)
        v = ros.bus_values()
        assert v["holding"] == "True" and int(v["commands_refused_publishers"]) > 0, v
        assert v["command_publishers"] == f"/driver_test_side, {INTRUDER}"
        assert goals() == [512, 512, 512]
        assert "more than one publisher" in node.output()
        # the intruder leaves: the driver follows the one publisher again
        bad.close()
        target = round(0.001 / ros.RADIUS / p.RAD_PER_TICK) * p.RAD_PER_TICK
        ros.wait_angles([target, 0.0, 0.0], [0.001, 0.0, 0.0])
        last = ros.bus_statuses()[-1]
        assert last.level != DiagnosticStatus.ERROR and "more than one" not in last.message
        node.wait_for_output("one publisher left", 5.0)
