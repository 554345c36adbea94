"""The model terms of one (q, qdot) as the controller uses them: ccr_model's ChainState (each term
computed at most once, shared with the offline plant) with the law's projector.
"""

from __future__ import annotations

import numpy as np

from ccr_model.chain import ClosedChain, ConstraintRankError
from ccr_model.fast import linalg
from ccr_model.plant import constrained_accelerations as plant_accelerations
from ccr_model.state import ChainState

#: Strain modes under which a tendon's generalized force is exactly B u for either sign of u
#: (the tendon stays parallel to the backbone; see ClosedChain.tendon_force).
_BENDING_MODES = frozenset({"ky", "kz"})

#: rank test of the constraint Jacobian (linalg.projector)
PROJECTOR_RCOND = 1e-9


def projector(A: np.ndarray, rcond: float) -> np.ndarray:
    """linalg.projector, raising ConstraintRankError when A lost row rank."""
    P, ok = linalg.projector(np.ascontiguousarray(A, dtype=float), rcond)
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


class StepTerms(ChainState):
    """ccr_model's per-state workspace (ChainState) with the law's projector: P comes from
    linalg.projector and its rank test (ConstraintRankError), not from ClosedChain.projector."""

    def projector(self, A: np.ndarray) -> np.ndarray:
        return projector(A, PROJECTOR_RCOND)


def constrained_accelerations(terms: StepTerms, theta: np.ndarray, force: np.ndarray,
                              baumgarte_time: float) -> np.ndarray:
    """qddot of M qdd + C qd + K q + D qd = F_g + force + A^T lambda with Baumgarte closure.

    ccr_model.plant's solve of the KKT system with Baumgarte closure, from terms that are
    already evaluated (Plant.accelerations would repeat the kinematics).
    """
    ch = terms.chain
    M = terms.mass_matrix(theta)
    f = terms.free_force(theta) + force
    if ch.n_c == 0:
        return np.linalg.solve(M, f)
    A, Adot_qd, e = terms.constraints
    return plant_accelerations(M, f, A, Adot_qd, e, terms.qd, baumgarte_time)[0]
