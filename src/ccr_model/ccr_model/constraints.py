"""The loop-closing joints: the constraint Jacobian A (eqs. 15, 18), Adot qdot and the pose error
e of every joint, and the projector P = I - A^+ A onto the motions they allow (Lemma 1)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .chain import ClosedChain
from .fast import linalg
from .state import ChainState

#: the rank test of A (linalg.projector): a pivot of the Cholesky factor of A A^T below this
#: times the largest. The pivots lie between A's extreme singular values, but rounding leaves an
#: A with dependent rows a pivot of about sqrt(eps) = 1.5e-8 times the largest, not 0: the
#: threshold sits well above that (the rig's ratio is 8.5e-3).
PROJECTOR_RCOND = 1e-6


class ConstraintRankError(RuntimeError):
    """The constraint Jacobian A lost row rank: the projector of Lemma 1 is undefined."""


class Constraints(NamedTuple):
    """The joints' terms at one state (6 rows per joint)."""

    A: np.ndarray  # (n_c, n)
    Adot_qd: np.ndarray  # (n_c,)
    e: np.ndarray  # (n_c,) log(g_b^-1 g_a g_off) per joint


def _constraints(chain: ClosedChain, state: ChainState) -> Constraints:
    A = np.zeros((chain.n_c, chain.n))
    Adot_qd = np.zeros(chain.n_c)
    e = np.zeros(chain.n_c)
    joint_error = chain.backend_module.joint_error
    for j, joint in enumerate(chain.joints):
        rows = slice(6 * j, 6 * j + 6)
        sa = state.end_state(joint.a)
        ia = joint.a.body
        Ad_off_inv = joint.Ad_offset_inv
        A[rows, chain.slices[ia]] = Ad_off_inv @ sa.J
        Adot_qd[rows] = Ad_off_inv @ (sa.Jdot @ state.qd[chain.slices[ia]])
        if joint.b is None:
            g_b = joint.world_pose
        else:
            sb = state.end_state(joint.b)
            ib = joint.b.body
            A[rows, chain.slices[ib]] -= sb.J
            Adot_qd[rows] -= sb.Jdot @ state.qd[chain.slices[ib]]
            g_b = sb.g
        e[rows] = joint_error(sa.g, joint.offset, g_b)
    return Constraints(A, Adot_qd, e)


def constraints(chain: ClosedChain, state: ChainState) -> Constraints:
    """A, Adot qdot and the loop-closure error e, once per state."""
    return state.term(chain, "constraints", _constraints)


def null_space_projector(A: np.ndarray) -> np.ndarray:
    """P = I - A^+ A of a constraint Jacobian A by linalg.projector (the compiled loops' own,
    with its rank test); ConstraintRankError when A lost row rank."""
    A = np.ascontiguousarray(A, dtype=float)
    P, ok = linalg.projector(A, PROJECTOR_RCOND)
    if not ok:
        sv = np.linalg.svd(A, compute_uv=False)
        raise ConstraintRankError(
            f"constraint Jacobian A ({A.shape[0]}x{A.shape[1]}) lost row rank: singular values "
            f"{sv[0]:.3e} .. {sv[-1]:.3e}; the projector P = I - A^+ A is undefined")
    return P


def _projector(chain: ClosedChain, state: ChainState) -> np.ndarray:
    return null_space_projector(constraints(chain, state).A)


def projector(chain: ClosedChain, state: ChainState) -> np.ndarray:
    """P = I - A^+ A, the orthogonal projector onto the null space of A (Lemma 1), once per
    state (null_space_projector); ConstraintRankError when A lost row rank."""
    return state.term(chain, "P", _projector)
