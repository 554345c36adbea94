"""The data of one state (q, qdot) of a chain: the kinematics of every body, evaluated once, and
every term derived from them, each computed at most once.

The model (ClosedChain) is immutable and computes nothing; a ChainState holds what was evaluated
at one state and is shared by whoever asks: the controller with theta_hat and the plant with the
true theta read the same kinematics. The terms are computed by the free functions of the
algorithm modules, each taking (chain, state) (task.task, dynamics.mass_matrix,
constraints.constraints, constraints.projector, tendons.tendons, ...), which keep their results
here: a term (per theta for M, C, F_g, per argument pair for the regressor) is computed on its
first request only.

A state assumes its q and qdot are not changed in place after construction (they are kept, not
copied, so that a caller can recognise its own arrays).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, Any

import numpy as np

from .kinematics import BodyKinematics, NodeState, chain_kinematics

if TYPE_CHECKING:
    from .chain import BodyEnd, ClosedChain


class ChainState:
    """Kinematics of every body at one (q, qdot) and the cache of the terms derived from them.

    bodies: per-body kinematics (evaluated by the chain's backend unless given).
    """

    def __init__(self, chain: ClosedChain, q: np.ndarray, qd: np.ndarray | None = None,
                 bodies: list[BodyKinematics] | None = None) -> None:
        q = np.asarray(q, dtype=float)
        qd = np.zeros(chain.n) if qd is None else np.asarray(qd, dtype=float)
        self.chain = chain
        self.q = q
        self.qd = qd
        self.bodies = chain_kinematics(chain, q, qd) if bodies is None else bodies
        self._terms: dict[Hashable, Any] = {}

    def end_state(self, end: BodyEnd) -> NodeState:
        """Pose, Jacobian and its rate at a body's base or tip."""
        bk = self.bodies[end.body]
        return bk.base if end.end == "base" else bk.tip

    def term(self, chain: ClosedChain, key: Hashable, compute: Callable[..., Any],
             *args: Any) -> Any:
        """The term ``key`` of this state: compute(chain, self, *args) on its first request, the
        value kept since on every later one (the algorithm modules' cache)."""
        if chain is not self.chain:
            raise ValueError("this state was evaluated for another chain (a variant of a chain "
                             "is a new chain: evaluate a ChainState of it)")
        value = self._terms.get(key)
        if value is None:
            value = self._terms[key] = compute(chain, self, *args)
        return value
