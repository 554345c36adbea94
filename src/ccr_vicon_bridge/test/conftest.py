"""Fixtures of the ccr_vicon_bridge tests: the rig, its equilibria, marker frames, a ROS peer.

Node tests start nodes as subprocesses in their own process group (the root conftest's
``spawn``, on this run's random ROS domain with localhost discovery) and talk to them through
``Peer``: an rclpy node in its own context, spun by a background thread. Every wait is bounded.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from ccr_model.config import default_system_path, load_system
from ccr_model.marker_set import MarkerSet, load_marker_set
from ccr_model.statics import solve_equilibrium

TENSIONS = np.array([10.0, 10.0, 10.0])


@dataclass
class Pose:
    """Truth at one configuration: tip poses by body name and the task point."""

    q: np.ndarray
    tips: dict[str, np.ndarray]
    midpoint: np.ndarray


def truth(chain, q: np.ndarray) -> Pose:
    kin = chain.kinematics(q)
    tips = {b.name: kin.bodies[i].tip.g.copy() for i, b in enumerate(chain.bodies)}
    return Pose(np.asarray(q), tips, chain.task(kin)[0].copy())


@pytest.fixture(scope="session")
def truth_of(chain) -> Callable[[np.ndarray], Pose]:
    """truth_of(q) -> Pose of the rig at q."""
    return lambda q: truth(chain, q)


@pytest.fixture(scope="session")
def markers_of() -> Callable[..., np.ndarray]:
    """markers_of(marker_set, tips, T_vw, noise=0, rng=None) -> positions (marker_positions)."""
    return marker_positions


@pytest.fixture(scope="session")
def chain():
    return load_system(default_system_path())


@pytest.fixture(scope="session")
def marker_set() -> MarkerSet:
    return load_marker_set()


@pytest.fixture(scope="session")
def rest(chain) -> Pose:
    return truth(chain, solve_equilibrium(chain).q)


@pytest.fixture(scope="session")
def tensioned(chain, rest) -> Pose:
    return truth(chain, solve_equilibrium(chain, tensions=TENSIONS, q0=rest.q).q)


def marker_positions(ms: MarkerSet, tips: dict[str, np.ndarray], T_vw: np.ndarray,
                     noise: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """Marker positions (n, 3) in the Vicon frame, in marker-set order (noise: m per axis)."""
    rows = []
    for tpl in ms.tips:
        g = T_vw @ tips[tpl.body]
        rows.append(tpl.points @ g[:3, :3].T + g[:3, 3])
    rows.append(ms.base_points @ T_vw[:3, :3].T + T_vw[:3, 3])
    pos = np.vstack(rows)
    if noise:
        pos = pos + noise * (rng or np.random.default_rng(0)).standard_normal(pos.shape)
    return pos


# ---------------------------------------------------------------------------------- ROS side
class Peer:
    """An rclpy participant in the test process: recording subscriptions and publishers."""

    def __init__(self, name: str = "ccr_vicon_bridge_test_peer") -> None:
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
               depth: int = 200) -> str:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        key = key or topic
        self.messages.setdefault(key, [])

        def on_msg(msg: Any) -> None:
            with self.lock:
                self.messages[key].append(msg)

        self.node.create_subscription(msg_type, topic, on_msg, QoSProfile(
            depth=depth, reliability=ReliabilityPolicy.RELIABLE))
        return key

    def got(self, key: str) -> list[Any]:
        with self.lock:
            return list(self.messages.get(key, []))

    def clear(self, key: str) -> None:
        with self.lock:
            self.messages[key] = []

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

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


@pytest.fixture
def peer(ros_domain_id) -> Iterator[Peer]:
    p = Peer()
    yield p
    p.close()
