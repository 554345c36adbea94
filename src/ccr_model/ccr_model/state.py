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

from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .kinematics import BodyKinematics, NodeState

if TYPE_CHECKING:
    from .chain import BodyEnd, ClosedChain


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
        self._by_theta: dict[bytes, dict[str, Any]] = {}
        self._regressors: dict[bytes, np.ndarray] = {}

    @classmethod
    def at(cls, chain: ClosedChain, q: np.ndarray, qd: np.ndarray | None = None) -> ChainState:
        return cls(chain, q, qd)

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
    # Per-theta terms live in one dict per theta (keyed by its bytes); lookups stay cheap
    # (no exceptions, one key per call) because the reference loop asks for them every step.
    def _at_theta(self, theta: np.ndarray | None) -> tuple[np.ndarray, dict[str, Any]]:
        th = self.chain.theta_nominal if theta is None else theta
        if type(th) is not np.ndarray or th.dtype != np.float64:
            th = np.asarray(th, dtype=float)
        key = th.tobytes()
        slot = self._by_theta.get(key)
        if slot is None:
            slot = self._by_theta[key] = {}
        return th, slot

    def _mass(self, th: np.ndarray, slot: dict[str, Any]) -> np.ndarray:
        M = slot.get("M")
        if M is None:
            M = slot["M"] = self.chain.mass_matrix(self, th)
        return M

    def _coriolis(self, th: np.ndarray, slot: dict[str, Any]) -> np.ndarray:
        C = slot.get("C")
        if C is None:
            C = slot["C"] = self.chain.coriolis_matrix(self, th)
        return C

    def _coriolis_force(self, th: np.ndarray, slot: dict[str, Any]) -> np.ndarray:
        Cqd = slot.get("Cqd")
        if Cqd is None:
            Cqd = slot["Cqd"] = self._coriolis(th, slot) @ self.qd
        return Cqd

    def _gravity(self, th: np.ndarray, slot: dict[str, Any]) -> np.ndarray:
        F = slot.get("Fg")
        if F is None:
            F = slot["Fg"] = self.chain.gravity_force(self, th)
        return F

    def mass_matrix(self, theta: np.ndarray | None = None) -> np.ndarray:
        """M(theta) (default nominal), computed once per theta."""
        return self._mass(*self._at_theta(theta))

    def coriolis_matrix(self, theta: np.ndarray | None = None) -> np.ndarray:
        """C(q, qdot; theta), computed once per theta."""
        return self._coriolis(*self._at_theta(theta))

    def coriolis_force(self, theta: np.ndarray | None = None) -> np.ndarray:
        """C qdot, computed once per theta."""
        return self._coriolis_force(*self._at_theta(theta))

    def gravity_force(self, theta: np.ndarray | None = None) -> np.ndarray:
        """F_g(theta), computed once per theta."""
        return self._gravity(*self._at_theta(theta))

    def free_force(self, theta: np.ndarray | None = None) -> np.ndarray:
        """F_g - K q - D qdot - C qdot: every generalized force but the inputs and A^T lambda,
        computed once per theta."""
        th, slot = self._at_theta(theta)
        f = slot.get("f")
        if f is None:
            ch = self.chain
            f = slot["f"] = (self._gravity(th, slot) - ch.K @ self.q - ch.D @ self.qd
                             - self._coriolis_force(th, slot))
        return f

    def potential_energy(self, theta: np.ndarray | None = None) -> float:
        th, slot = self._at_theta(theta)
        U = slot.get("U")
        if U is None:
            U = slot["U"] = self.chain.potential_energy(self, th)
        return U

    def kinetic_energy(self, theta: np.ndarray | None = None) -> float:
        return float(0.5 * self.qd @ self.mass_matrix(theta) @ self.qd)

    def regressor(self, qd_r: np.ndarray, qdd_r: np.ndarray) -> np.ndarray:
        """Y(q, qdot, qdot_r, qddot_r), computed once per (qdot_r, qddot_r)."""
        key = np.asarray(qd_r, dtype=float).tobytes() + np.asarray(qdd_r, dtype=float).tobytes()
        Y = self._regressors.get(key)
        if Y is None:
            Y = self._regressors[key] = self.chain.regressor(self, qd_r, qdd_r)
        return Y
