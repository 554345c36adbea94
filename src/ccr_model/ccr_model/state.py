"""The data of one state (q, qdot) of a chain: kinematics once, every derived term at most once.

The model (ClosedChain) is immutable; a ChainState holds everything evaluated at one state and is
shared by whoever asks: the controller with theta_hat and the plant with the true theta use the
same kinematics, and each term (M(theta) per theta, C qdot, F_g, A / Adot qdot / e, the task
point, the tendons, the regressor per (qdot_r, qddot_r)) is computed on first use only. M, C and
F_g are linear in theta; the constraints, the task Jacobian and the tendon map do not depend on it.

A state assumes its q and qdot are not changed in place after construction (they are kept, not
copied, so that a caller can recognise its own arrays).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .kinematics import BodyKinematics, NodeState

if TYPE_CHECKING:
    from .chain import BodyEnd, ClosedChain


def _key(*arrays: np.ndarray | None) -> Hashable:
    return tuple(None if a is None else np.asarray(a, dtype=float).tobytes() for a in arrays)


class ChainState:
    """Kinematics of every body at one (q, qdot) and the terms derived from them, cached.

    bodies: per-body kinematics (evaluated by the chain's backend unless given).
    The projector P uses projector(A) (ClosedChain.projector); a user whose law needs another
    rank test overrides projector in a subclass (ccr_controller.terms.StepTerms).
    """

    def __init__(self, chain: ClosedChain, q: np.ndarray, qd: np.ndarray | None = None,
                 bodies: list[BodyKinematics] | None = None) -> None:
        q = np.asarray(q, dtype=float)
        qd = np.zeros(chain.n) if qd is None else np.asarray(qd, dtype=float)
        self.chain = chain
        self.q = q
        self.qd = qd
        self.bodies = chain.body_kinematics(q, qd) if bodies is None else bodies
        self._memo: dict[Hashable, Any] = {}

    @classmethod
    def at(cls, chain: ClosedChain, q: np.ndarray, qd: np.ndarray | None = None) -> ChainState:
        return cls(chain, q, qd)

    def memo(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """compute() the first time key is asked for at this state, the stored value after."""
        try:
            return self._memo[key]
        except KeyError:
            value = self._memo[key] = compute()
            return value

    # ------------------------------------------------------------------ geometry
    def end_state(self, end: BodyEnd) -> NodeState:
        return self.chain.end_state(self, end)

    @cached_property
    def task(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Task point x, its Jacobian J (3 x n) and Jdot qdot."""
        return self.chain.task(self)

    @cached_property
    def constraints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A, Adot qdot and the loop-closure error e."""
        return self.chain.constraints(self)

    def projector(self, A: np.ndarray) -> np.ndarray:
        """P of A (the hook for P): ClosedChain.projector, SVD with its rank test."""
        return self.chain.projector(A)

    @cached_property
    def P(self) -> np.ndarray:
        """Orthogonal projector onto the null space of A (Lemma 1)."""
        return self.projector(self.constraints[0])

    @cached_property
    def tendons(self) -> tuple[np.ndarray, np.ndarray]:
        """Actuated tendons' displacements S (absolute, m) and dS/dq = B^T."""
        return self.chain.tendon_geometry(self)

    @property
    def B(self) -> np.ndarray:
        """Tendon map B = (dS/dq)^T (n x m)."""
        return self.tendons[1].T

    def tendon_force(self, u: np.ndarray, linear: bool = False) -> np.ndarray:
        """Generalized force of signed tensions u: B u when the tendon model is linear in u
        (bending-only bodies), else ClosedChain.tendon_force (the pulling side of each pair)."""
        if linear:
            return self.B @ u
        return self.chain.tendon_force(self, u)

    # ------------------------------------------------------------------ dynamics
    def _theta(self, theta: np.ndarray | None) -> np.ndarray:
        return self.chain.theta_nominal if theta is None else theta

    def mass_matrix(self, theta: np.ndarray | None = None) -> np.ndarray:
        """M(theta) (default nominal), computed once per theta."""
        th = self._theta(theta)
        return self.memo(("M",) + _key(th), lambda: self.chain.mass_matrix(self, th))

    def coriolis_matrix(self, theta: np.ndarray | None = None) -> np.ndarray:
        """C(q, qdot; theta), computed once per theta."""
        th = self._theta(theta)
        return self.memo(("C",) + _key(th), lambda: self.chain.coriolis_matrix(self, th))

    def coriolis_force(self, theta: np.ndarray | None = None) -> np.ndarray:
        """C qdot, computed once per theta."""
        th = self._theta(theta)
        return self.memo(("Cqd",) + _key(th), lambda: self.coriolis_matrix(th) @ self.qd)

    def gravity_force(self, theta: np.ndarray | None = None) -> np.ndarray:
        """F_g(theta), computed once per theta."""
        th = self._theta(theta)
        return self.memo(("Fg",) + _key(th), lambda: self.chain.gravity_force(self, th))

    def regressor(self, qd_r: np.ndarray, qdd_r: np.ndarray) -> np.ndarray:
        """Y(q, qdot, qdot_r, qddot_r), computed once per (qdot_r, qddot_r)."""
        return self.memo(("Y",) + _key(qd_r, qdd_r),
                         lambda: self.chain.regressor(self, qd_r, qdd_r))

    def kinetic_energy(self, theta: np.ndarray | None = None) -> float:
        return float(0.5 * self.qd @ self.mass_matrix(theta) @ self.qd)

    def potential_energy(self, theta: np.ndarray | None = None) -> float:
        th = self._theta(theta)
        return self.memo(("U",) + _key(th), lambda: self.chain.potential_energy(self, th))

    def free_force(self, theta: np.ndarray | None = None) -> np.ndarray:
        """F_g - K q - D qdot - C qdot: every generalized force but the inputs and A^T lambda."""
        ch = self.chain
        th = self._theta(theta)
        return self.memo(("f",) + _key(th), lambda: (self.gravity_force(th) - ch.K @ self.q
                                                     - ch.D @ self.qd - self.coriolis_force(th)))
