"""`ccr-launch hardware --host NAME` as docs/hardware.md's recipe runs it, one host per network
namespace: each PC names the others in ROS_STATIC_PEERS (the launcher then keeps multicast
off and discovers only them), the capture PC runs the source, the control PC the bridge, the
controller and the recorder, the bus PC the driver.

What cannot be had here is replaced through the graph's own arguments, and only that: the
capture system is the motioncapture library's `mock` system (`mocap_type:=mock`, the rig's
rest pose as fixed rigid bodies, `mocap_options:=`), and the servos are the bus emulator's
pseudo-terminal (`port:=`). Every node is the hardware graph's, with its parameter files.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from netns import Network, unavailable

from ccr_bringup.bag_reader import BagReader
from ccr_common import topics
from ccr_model.state import ChainState
from ros_helpers import console_script

REASON = unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")
HOSTS = ("capture", "control", "bus")
IDS = (1, 2, 3)


def rest_bodies() -> str:
    """The mock's rigid bodies: the base plate at the world frame, each tip at its rest pose."""
    from ccr_common.poses import quaternion_of
    from ccr_model.config import default_system_path, load_system
    from ccr_model.statics import solve_equilibrium

    chain = load_system(default_system_path())
    kin = ChainState(chain, solve_equilibrium(chain).q)
    poses = {"base_plate": np.eye(4), **{f"{b.name}_tip": kin.bodies[i].tip.g
                                         for i, b in enumerate(chain.bodies) if b.name != "rod"}}
    items = []
    for name, g in poses.items():
        q = quaternion_of(g[:3, :3])
        numbers = [*g[:3, 3], q.w, q.x, q.y, q.z]
        items.append(f"{name}({','.join(f'{v:.9g}' for v in numbers)})")
    return ";".join(items)


@pytest.fixture
def net() -> Iterator[Network]:
    with Network("ccrh", HOSTS, subnet=1) as n:
        yield n
    assert not n.leftovers()


def test_the_hardware_graph_on_three_pcs_with_static_peers(net: Network, tmp_path: Path,
                                                            ros_domain_id: int) -> None:
    from ccr_dynamixel_driver.emulator_process import EmulatorProcess

    bag = tmp_path / "hardware.mcap"
    per_host = {"capture": ["mocap_type:=mock", "vicon_host:=",
                            f'mocap_options:=["rigid_bodies={rest_bodies()}", "frequency=100"]'],
                "control": ["record:=true", f"output:={bag}"],
                "bus": []}
    with EmulatorProcess(ids=IDS) as emu:  # the pty is a file: reachable from every namespace
        launches = {}
        for host in ("bus", "control", "capture"):
            others = ";".join(net.address(h) for h in HOSTS if h != host)
            launches[host] = net.start(
                host, [console_script("ccr-launch"), "hardware", "--host", host,
                       f"port:={emu.port}", *per_host[host]],
                name=f"ccr-launch-{host}", cwd=tmp_path,
                extra_env={"ROS_STATIC_PEERS": others})
        try:
            for host, launch in launches.items():
                launch.wait_for_output(r"peers on other hosts seen after", timeout=180)
                out = launch.output()
                assert f"[launch] hosts {host} of" in out
                assert "discovery LOCALHOST with static peers 10.200.1." in out, out[-2000:]
            launches["bus"].wait_for_output(r"\[launch\] driver: active", timeout=60)
            assert [emu.register(i, "torque_enable") for i in IDS] == [1, 1, 1]
            # the loop spans the three hosts: the driver goes on writing goals
            def writes() -> int:
                return min(int(emu.counters(i)["goal_writes"]) for i in IDS)
            first = writes()
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and writes() < first + 25:
                time.sleep(0.2)
            assert writes() >= first + 25, "the driver stopped writing goals"
        finally:
            for host in ("bus", "control", "capture"):  # the driver first: torque off
                launches[host].send_signal_group(signal.SIGINT)
                rc = launches[host].wait(60)
                assert rc == 0, launches[host].output()[-3000:]
        assert [emu.register(i, "torque_enable") for i in IDS] == [0, 0, 0]
    # the control PC's bag holds what came over the network: the capture PC's poses, the bus
    # PC's motor states, and the control PC's own midpoints and commands
    wanted = {topics.resolve(t) for t in (topics.SUBJECT_POSES, topics.MOTOR_STATES,
                                          topics.MIDPOINT, topics.TENDON_COMMAND)}
    recorded = {m.topic for m in BagReader(bag).messages(sorted(wanted))}
    assert recorded == wanted, recorded
