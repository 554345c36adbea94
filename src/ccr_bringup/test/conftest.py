"""Fixtures of the ccr_bringup tests: a ROS peer in the test process and bag helpers.

Node tests start ``ccr_recorder`` / ``ccr_player`` as subprocesses through the root
conftest's ``spawn`` (own process group, this run's ROS domain, localhost discovery) and talk
to them through ``Peer``: an rclpy node in its own context, spun by a background thread,
collecting messages with their receive time under a lock. Every wait is bounded.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

#: rclpy import + node creation take ~0.4 s idle; a loaded 2-core machine is much slower
READY_TIMEOUT = 30.0


def node_command(name: str, module: str) -> list[str]:
    """The installed console script, else the module (before the entry point is installed)."""
    exe = Path(sys.executable).parent / name
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


def params_file(path: Path, node: str, params: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
    return path


class Peer:
    """Publishers and recording subscriptions in the test process."""

    def __init__(self, name: str = "ccr_bringup_test_peer") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.messages: dict[str, list[tuple[float, Any]]] = {}
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.02)
            except Exception:  # noqa: BLE001 - context shut down under us at teardown
                if self._stop:
                    return
                raise

    @staticmethod
    def qos(reliable: bool = True, depth: int = 100):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        return QoSProfile(depth=depth, reliability=(ReliabilityPolicy.RELIABLE if reliable
                                                    else ReliabilityPolicy.BEST_EFFORT))

    def record(self, msg_type: Any, topic: str, reliable: bool = True) -> None:
        self.messages.setdefault(topic, [])

        def on_msg(msg: Any) -> None:
            with self.lock:
                self.messages[topic].append((time.monotonic(), msg))

        self.node.create_subscription(msg_type, topic, on_msg, self.qos(reliable, 1000))

    def got(self, topic: str) -> list[tuple[float, Any]]:
        with self.lock:
            return list(self.messages.get(topic, []))

    def publisher(self, msg_type: Any, topic: str, reliable: bool = True):
        return self.node.create_publisher(msg_type, topic, self.qos(reliable))

    @staticmethod
    def wait_for(predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            time.sleep(0.02)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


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
        cfg = params_file(tmp_path / f"{exe}-{count}.yaml", exe, params)
        proc = spawn([*node_command(exe, modules[exe]), *args, "--ros-args", "--params-file",
                      str(cfg)], name=f"{exe}-{count}")
        if ready:
            proc.wait_for_output(r"\]: ready", timeout=READY_TIMEOUT)
        return proc

    return start


@pytest.fixture
def peer(ros_domain_id) -> Iterator[Peer]:
    p = Peer()
    yield p
    p.close()
