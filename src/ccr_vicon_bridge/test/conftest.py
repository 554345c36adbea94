"""Fixtures of the ccr_vicon_bridge tests: the rig, its equilibria, marker frames, a ROS peer.

Node tests start nodes as subprocesses in their own process group (the root conftest's
``spawn``, on this run's random ROS domain with localhost discovery) and talk to them through
``ros_helpers.RosPeer``: an rclpy node in its own context, spun by a background thread.
Every wait is bounded.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import pytest

from ccr_model.config import default_system_path, load_system
from ccr_model.marker_set import MarkerSet, load_marker_set
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task
from ros_helpers import RosPeer

TENSIONS = np.array([10.0, 10.0, 10.0])


@dataclass
class Pose:
    """Truth at one configuration: tip poses by body name and the task point."""

    q: np.ndarray
    tips: dict[str, np.ndarray]
    midpoint: np.ndarray


def truth(chain, q: np.ndarray) -> Pose:
    kin = ChainState(chain, q)
    tips = {b.name: kin.bodies[i].tip.g.copy() for i, b in enumerate(chain.bodies)}
    return Pose(np.asarray(q), tips, task(chain, kin).x.copy())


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
@pytest.fixture
def peer(ros_domain_id) -> Iterator[RosPeer]:
    p = RosPeer("ccr_vicon_bridge_test_peer", record_depth=200)
    yield p
    p.close()
