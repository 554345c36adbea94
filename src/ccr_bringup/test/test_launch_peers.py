"""A host's part of a split graph waits for its peers: `ccr-launch GRAPH --host bus` configures
the driver at once but activates it (torque on) only once the controller's subscription on
the control host is seen; with --peers-timeout, peers that never come fail the launch.

One machine here: the peer is a node of the test process, and discovery is kept to this host
with --discovery LOCALHOST (tests/distributed runs the same across network namespaces).
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

from ros_helpers import RosPeer, console_script

GRAPH = """
arguments: {port: ""}
ready:
  - {topic: ccr/midpoint, node: peer_controller}
  - {topic: ccr/tendon_command, node: ccr_dynamixel_driver}
nodes:
  - name: controller
    command: [python3, -c, "import time; time.sleep(600)"]
    ros_name: peer_controller
    host: control
  - name: driver
    package: ccr_dynamixel_driver
    executable: ccr_dynamixel_driver_node
    params_files: [package://ccr_dynamixel_driver/config/driver.yaml]
    parameters: {port: $(port)}
    ros_name: ccr_dynamixel_driver
    lifecycle: true
    required: true
    host: bus
"""
IDS = (1, 2, 3)


def launch_bus(spawn, tmp_path: Path, port: str, *extra: str):
    graph = tmp_path / "split.graph.yaml"
    graph.write_text(GRAPH)
    return spawn([console_script("ccr-launch"), str(graph), "--host", "bus",
                  "--discovery", "LOCALHOST", f"port:={port}", *extra], name="ccr-launch-bus")


def test_the_driver_is_activated_once_its_peer_on_the_control_host_is_there(
        spawn, tmp_path: Path) -> None:
    from geometry_msgs.msg import PointStamped

    from ccr_dynamixel_driver.emulator_process import EmulatorProcess

    with EmulatorProcess(ids=IDS) as emu:
        launch = launch_bus(spawn, tmp_path, emu.port)
        launch.wait_for_output(r"waiting for peers on other hosts: peer_controller on "
                               r"/ccr/midpoint \(host control\)", timeout=90)
        time.sleep(2.0)  # configured meanwhile, but no torque without a controller
        assert "driver: active" not in launch.output()
        assert [emu.register(i, "torque_enable") for i in IDS] == [0, 0, 0]
        peer = RosPeer("peer_controller")
        try:
            peer.record(PointStamped, "/ccr/midpoint", reliable=False)
            launch.wait_for_output(r"peers on other hosts seen after", timeout=30)
            launch.wait_for_output(r"\[launch\] driver: active", timeout=30)
            assert [emu.register(i, "torque_enable") for i in IDS] == [1, 1, 1]
        finally:
            peer.close()
        out = launch.output()
        assert out.index("configure, then activate") < out.index("waiting for peers")
        assert "hosts bus of control, bus; discovery LOCALHOST" in out
        launch.send_signal_group(signal.SIGINT)
        assert launch.wait(timeout=30) == 0, launch.output()[-3000:]
        assert [emu.register(i, "torque_enable") for i in IDS] == [0, 0, 0]


def test_peers_that_never_come_fail_the_launch_within_its_timeout(spawn,
                                                                   tmp_path: Path) -> None:
    from ccr_dynamixel_driver.emulator_process import EmulatorProcess

    with EmulatorProcess(ids=IDS) as emu:
        launch = launch_bus(spawn, tmp_path, emu.port, "--peers-timeout", "3")
        rc = launch.wait(timeout=120)
        out = launch.output()
        assert rc == 1, out[-3000:]
        assert "peers on other hosts not seen within 3 s: peer_controller on /ccr/midpoint " \
               "(host control)" in out
        assert "driver: active" not in out
        assert [emu.register(i, "torque_enable") for i in IDS] == [0, 0, 0]
