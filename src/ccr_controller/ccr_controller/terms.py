"""The model terms of one (q, qdot), computed at most once and shared.

One kinematics pass serves the controller (with theta_hat) and, in the offline harness, the
plant (with the true theta): M, C, F_g and Y are linear in theta, the constraints, the task
Jacobian and the tendon map do not depend on it at all.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ccr_model.chain import ChainKinematics, ClosedChain, ConstraintRankError
from ccr_model.plant import constrained_accelerations as plant_accelerations

from . import kernel

#: Strain modes under which a tendon's generalized force is exactly B u for either sign of u
#: (the tendon stays parallel to the backbone; see ClosedChain.tendon_force).
_BENDING_MODES = frozenset({"ky", "kz"})

#: rank test of the constraint Jacobian (kernel.projector)
PROJECTOR_RCOND = 1e-9


def projector(A: np.ndarray, rcond: float) -> np.ndarray:
    """kernel.projector, raising ConstraintRankError when A lost row rank."""
    P, ok = kernel.projector(np.ascontiguousarray(A, dtype=float), rcond)
    if not ok:
        sv = np.linalg.svd(A, compute_uv=False)
        raise ConstraintRankError(
            f"constraint Jacobian A ({A.shape[0]}x{A.shape[1]}) lost row rank: singular values "
            f"{sv[0]:.3e} .. {sv[-1]:.3e}; the projector P = I - A^+ A is undefined")
    return P


def tendon_force_is_linear(chain: ClosedChain) -> bool:
    """True when chain.tendon_force(kin, u) == tendon_map(kin) @ u for every u (bending only)."""
    bodies = {chain.tendons[i].body for i in chain.actuated}
    return all(set(chain.bodies[b].basis.modes) <= _BENDING_MODES for b in bodies)


class StepTerms:
    """Lazily evaluated, cached model terms at one state (q, qdot)."""

    def __init__(self, chain: ClosedChain, kin: ChainKinematics) -> None:
        self.chain = chain
        self.kin = kin

    @classmethod
    def at(cls, chain: ClosedChain, q: np.ndarray, qd: np.ndarray) -> StepTerms:
        return cls(chain, chain.kinematics(q, qd))

    @property
    def q(self) -> np.ndarray:
        return self.kin.q

    @property
    def qd(self) -> np.ndarray:
        return self.kin.qd

    def mass_matrix(self, theta: np.ndarray) -> np.ndarray:
        """M at theta; the last one is cached (plant and Lyapunov function share the true M)."""
        key = np.asarray(theta, dtype=float).tobytes()
        cached = self.__dict__.get("_mass")
        if cached is None or cached[0] != key:
            cached = (key, self.chain.mass_matrix(self.kin, theta))
            self.__dict__["_mass"] = cached
        return cached[1]

    @cached_property
    def constraints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A, Adot qdot and the loop-closure error e."""
        return self.chain.constraints(self.kin)

    @cached_property
    def P(self) -> np.ndarray:
        """Orthogonal projector onto the null space of A (Lemma 1), the law's (kernel.py)."""
        return projector(self.constraints[0], PROJECTOR_RCOND)

    @cached_property
    def task(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Midpoint x, its Jacobian J (3 x n) and Jdot qdot."""
        return self.chain.task(self.kin)

    @cached_property
    def tendons(self) -> tuple[np.ndarray, np.ndarray]:
        """Tendon displacements S (absolute, m) and dS/dq = B^T."""
        return self.chain.tendon_geometry(self.kin)

    @property
    def B(self) -> np.ndarray:
        return self.tendons[1].T

    def tendon_force(self, u: np.ndarray, linear: bool) -> np.ndarray:
        if linear:
            return self.B @ u
        return self.chain.tendon_force(self.kin, u)


def constrained_accelerations(terms: StepTerms, theta: np.ndarray, force: np.ndarray,
                              baumgarte_time: float) -> np.ndarray:
    """qddot of M qdd + C qd + K q + D qd = F_g + force + A^T lambda with Baumgarte closure.

    ccr_model.plant's solve of the KKT system with Baumgarte closure, from terms that are
    already evaluated (Plant.accelerations would repeat the kinematics).
    """
    ch, kin = terms.chain, terms.kin
    q, qd = kin.q, kin.qd
    M = terms.mass_matrix(theta)
    f = (ch.gravity_force(kin, theta) - ch.K @ q - ch.D @ qd
         - ch.coriolis_matrix(kin, theta) @ qd + force)
    if ch.n_c == 0:
        return np.linalg.solve(M, f)
    A, Adot_qd, e = terms.constraints
    return plant_accelerations(M, f, A, Adot_qd, e, qd, baumgarte_time)[0]
