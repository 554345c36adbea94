"""Fixtures of the ccr_sim tests: the rig model, and for node tests a ROS peer in this process.

Node tests start ``ccr_sim_node`` as a subprocess in its own process group (the root
conftest's ``spawn``, on this run's ROS domain with localhost discovery) and talk to it through
``ros_helpers.RosPeer``: an rclpy node in its own context, spun by a background thread,
collecting messages under a lock. Every wait is bounded.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from ccr_model.config import default_system_path, load_system
from ros_helpers import RosPeer, node_command, params_file

#: The first start in a fresh environment compiles the model's numba kernels.
NODE_READY_TIMEOUT = 180.0


@pytest.fixture(scope="session")
def chain():
    return load_system(default_system_path())


@pytest.fixture(scope="session")
def true_start(chain) -> np.ndarray:
    """Zero-tension equilibrium of the plant with the default inertia scale 0.7."""
    from ccr_sim.params import DEFAULTS
    from ccr_sim.simulation import true_equilibrium
    return true_equilibrium(chain, DEFAULTS["inertia_scale"]).q


# ---------------------------------------------------------------------------------- ROS side
@pytest.fixture
def start_sim(spawn, tmp_path) -> Callable[..., Any]:
    """start_sim(name, **params) -> NodeProcess once it logged 'ready' (root ``spawn`` kills it).

    The parameters go to a params file under ``/**``, the way a launch file passes them.
    """

    def start(name: str = "sim", **params: Any):
        path = params_file(tmp_path / f"{name}.yaml", params)
        proc = spawn([*node_command("ccr_sim_node", "ccr_sim.node"), "--ros-args",
                      "--params-file", str(path)], name=f"ccr_sim_node-{name}")
        proc.wait_for_output(r"\]: ready: ", timeout=NODE_READY_TIMEOUT)
        return proc

    return start


@pytest.fixture
def ros_peer(ros_domain_id) -> Iterator[RosPeer]:
    peer = RosPeer("ccr_sim_test_peer")
    yield peer
    peer.close()

