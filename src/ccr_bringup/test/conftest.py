"""Fixtures of the ccr_bringup tests: a ROS peer in the test process and bag helpers.

Node tests start ``ccr_recorder`` / ``ccr_player`` as subprocesses through the root
conftest's ``spawn`` (own process group, this run's ROS domain, localhost discovery) and talk
to them through ``ros_helpers.RosPeer``: an rclpy node in its own context, spun by a
background thread, collecting messages with their receive time under a lock. Every wait is
bounded.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from ros_helpers import RosPeer, node_command, params_file

#: rclpy import + node creation take ~0.4 s idle; a loaded 2-core machine is much slower
READY_TIMEOUT = 30.0


@pytest.fixture
def launch(spawn, tmp_path) -> Callable[..., Any]:
    """launch(exe, params, ready=True, args=()) -> NodeProcess (the root ``spawn`` kills it).

    ``exe`` is ``ccr_recorder`` or ``ccr_player``; the parameters go to a params file under
    that node's name. With ``ready`` it returns once the node logged 'ready'.
    """
    modules = {"ccr_recorder": "ccr_bringup.recorder_node", "ccr_player": "ccr_bringup.player_node"}
    count = 0

    def start(exe: str, params: dict[str, Any], ready: bool = True, args: tuple[str, ...] = ()):
        nonlocal count
        count += 1
        cfg = params_file(tmp_path / f"{exe}-{count}.yaml", params, exe)
        proc = spawn([*node_command(exe, modules[exe]), *args, "--ros-args", "--params-file",
                      str(cfg)], name=f"{exe}-{count}")
        if ready:
            proc.wait_for_output(r"\]: ready", timeout=READY_TIMEOUT)
        return proc

    return start


@pytest.fixture
def peer(ros_domain_id) -> Iterator[RosPeer]:
    # entries are (receive time, msg): the player tests check the replay timing
    p = RosPeer("ccr_bringup_test_peer", record_depth=1000, publisher_depth=100,
                spin_period=0.02, receive_times=True)
    yield p
    p.close()
