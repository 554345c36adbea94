"""What a plant state message reports, in one compiled call (lockstep publishes it every period).

Simulation.snapshot through ccr_model's Python ChainState dispatches a dozen compiled kernels and
assembles the mass matrix and the constraints in Python: on a 2-core machine that was the
largest part of the simulator's work per lockstep period, more than the plant step itself. Here
the same quantities come from ccr_model.fast's packed kernels (the ones the compiled plant step
uses): the task point, the loop-closure error, 1/2 qd^T M qd and the elastic plus gravitational
potential energy. The chain must be one the packed kernels model exactly (``supported``); the
Python path stays the reference, and a test keeps both equal.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccr_model.chain import ClosedChain
from ccr_model.fast.constraints import constraint_terms
from ccr_model.fast.dynamics import inertial_terms
from ccr_model.fast.kinematics import chain_kinematics
from ccr_model.task import task_node


def supported(chain: ClosedChain) -> bool:
    """The packed kernels' backend and a task point on a node."""
    return chain.backend == "fast" and task_node(chain) is not None


@njit(cache=True)
def plant_outputs(pk, q, qd, theta, task_body, task_node):
    """(midpoint (3,), |loop-closure error|, kinetic energy, potential energy) at (q, qd)."""
    G, J, Jd = chain_kinematics(pk, q, qd)
    _, _, e = constraint_terms(pk, G, J, Jd, qd)
    M, _ = inertial_terms(pk, G, J, Jd, q, qd, theta)
    kinetic = 0.5 * (qd @ (M @ qd))
    potential = 0.5 * (q @ (pk.K @ q))
    g = pk.gravity
    for b in range(pk.free.shape[0]):
        s = 0.0
        for p in range(pk.nq[b]):
            R = G[b, p + 1]
            s += pk.quad_w[b, p] * (R[0, 3] * g[0] + R[1, 3] * g[1] + R[2, 3] * g[2])
        potential -= theta[4 * b + 3] * s
    return G[task_body, task_node, :3, 3].copy(), np.sqrt(e @ e), kinetic, potential
