"""The task point (the rod's midpoint on the rig) and any other point of a body: world position,
its Jacobian dp/dq and the rate term Jdot qdot."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .chain import ClosedChain
from .state import ChainState

#: an X this close to a kinematic node is that node
_NODE_TOL = 1e-12


class TaskTerms(NamedTuple):
    """A point of the chain at one state."""

    x: np.ndarray  # (3,) world position [m]
    J: np.ndarray  # (3, n) dx/dq
    Jdot_qd: np.ndarray  # (3,) Jdot qdot, so that xddot = J qddot + Jdot qdot


def point(chain: ClosedChain, state: ChainState, body: int, X: float) -> TaskTerms:
    """The point at arc length X of a body (uncached: any point)."""
    st = state.bodies[body].at(X)
    R = st.g[:3, :3]
    sl = chain.slices[body]
    qd = state.qd[sl]
    eta = st.J @ qd
    # pdot = R v, so pddot = R (Jdot qd + J qdd)_v + R (w x v)
    Jp = np.zeros((3, chain.n))
    Jp[:, sl] = R @ st.J[3:]
    Jdot_qd = R @ (st.Jdot[3:] @ qd + np.cross(eta[:3], eta[3:]))
    return TaskTerms(st.g[:3, 3].copy(), Jp, Jdot_qd)


def _task(chain: ClosedChain, state: ChainState) -> TaskTerms:
    return point(chain, state, chain.task_point.body, chain.task_point.X)


def task(chain: ClosedChain, state: ChainState) -> TaskTerms:
    """The task point (chain.task_point: the rod midpoint on the rig), once per state."""
    return state.term(chain, "task", _task)


def task_node(chain: ClosedChain) -> int | None:
    """Index of the kinematic node at the task point, or None when it lies between nodes (the
    compiled paths read the task point at its node: fast.kinematics.task_point)."""
    tp = chain.task_point
    nodes = chain.bodies[tp.body].nodes
    k = int(np.argmin(np.abs(nodes - tp.X)))
    return k if abs(nodes[k] - tp.X) <= _NODE_TOL else None
