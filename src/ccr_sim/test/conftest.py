"""Fixtures of the ccr_sim tests: the rig model, and for node tests a ROS peer in this process.

Node tests start ``ccr_sim_node`` as a subprocess in its own process group (the root
conftest's ``spawn``, on this run's ROS domain with localhost discovery) and talk to it through
``RosPeer``: an rclpy node in its own context, spun by a background thread, collecting messages
under a lock. Every wait is bounded.
"""

from __future__ import annotations

import shutil
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ccr_model.config import default_system_path, load_system

#: The first start in a fresh environment compiles the model's numba kernels.
NODE_READY_TIMEOUT = 180.0


@pytest.fixture(scope="session")
def chain():
    return load_system(default_system_path())


@pytest.fixture(scope="session")
def true_start(chain) -> np.ndarray:
    """Zero-tension equilibrium of the plant with the default inertia scale 0.7."""
    from ccr_sim.simulation import DEFAULTS, true_equilibrium
    return true_equilibrium(chain, DEFAULTS["inertia_scale"]).q


# ---------------------------------------------------------------------------------- ROS side
def sim_command() -> list[str]:
    """The installed console script, else the module (before the entry point is installed)."""
    exe = Path(sys.executable).parent / "ccr_sim_node"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ccr_sim_node")
    return [found] if found else [sys.executable, "-m", "ccr_sim.node"]


@pytest.fixture
def start_sim(spawn, tmp_path) -> Callable[..., Any]:
    """start_sim(name, **params) -> NodeProcess once it logged 'ready' (root ``spawn`` kills it).

    The parameters go to a params file under ``/**``, the way a launch file passes them.
    """

    def start(name: str = "sim", **params: Any):
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
        proc = spawn([*sim_command(), "--ros-args", "--params-file", str(path)],
                     name=f"ccr_sim_node-{name}")
        proc.wait_for_output(r"\]: ready: ", timeout=NODE_READY_TIMEOUT)
        return proc

    return start


class RosPeer:
    """An rclpy participant in the test process: subscriptions that record, a publisher."""

    def __init__(self, name: str = "ccr_sim_test_peer") -> None:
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
        self.messages: dict[str, list[Any]] = {}
        self._subs: dict[str, list[Any]] = {}
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - context shut down under us at teardown
                if self._stop:
                    return
                raise

    def record(self, msg_type: Any, topic: str, key: str | None = None,
               callback: Callable[[Any], None] | None = None, depth: int = 100) -> str:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        key = key or topic
        self.messages.setdefault(key, [])

        def on_msg(msg: Any) -> None:
            with self.lock:
                self.messages[key].append(msg)
            if callback is not None:
                callback(msg)

        sub = self.node.create_subscription(
            msg_type, topic, on_msg, QoSProfile(depth=depth,
                                                reliability=ReliabilityPolicy.RELIABLE))
        self._subs.setdefault(key, []).append(sub)
        return key

    def forget(self, key: str) -> None:
        """Stop recording ``key`` (its subscriptions go away, its messages stay)."""
        for sub in self._subs.pop(key, []):
            self.node.destroy_subscription(sub)

    def got(self, key: str) -> list[Any]:
        with self.lock:
            return list(self.messages.get(key, []))

    def publisher(self, msg_type: Any, topic: str, depth: int = 10):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        return self.node.create_publisher(
            msg_type, topic, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))

    def wait_for(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            time.sleep(0.02)

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 20.0) -> Any:
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"service {name} not available within {timeout} s")
            future = client.call_async(request)
            deadline = time.monotonic() + timeout
            while not future.done():
                if time.monotonic() > deadline:
                    raise TimeoutError(f"service {name} did not answer within {timeout} s")
                time.sleep(0.01)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros_peer(ros_domain_id) -> Iterator[RosPeer]:
    peer = RosPeer()
    yield peer
    peer.close()

