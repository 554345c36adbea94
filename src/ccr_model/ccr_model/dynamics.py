"""The dynamics of the chain at one state: M, C, F_g (eqs. 13, 14, 31), the regressor Y (eqs.
29-33), the energies, and the constrained accelerations of
M qdd + C qd + K q + D qd = F_g + tau + A^T lambda (eq. 19) with the loops kept by Baumgarte
stabilisation, A qdd + Adot qd + 2/T A qd + e/T^2 = 0.

M, C and F_g are linear in theta (4 parameters per body, eq. 28); each is computed once per
state and theta (default nominal), the regressor once per (qdot_r, qddot_r).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .chain import ClosedChain
from .constraints import constraints
from .fast import linalg
from .state import ChainState


def screw_inertia(theta_b: np.ndarray) -> np.ndarray:
    """The diagonal of M_s = theta_x E_x + theta_y E_y + theta_z E_z + theta_A E_A (eq. 28)."""
    return np.array([theta_b[0], theta_b[1], theta_b[2], theta_b[3], theta_b[3], theta_b[3]])


def _per_body(chain: ClosedChain, theta: np.ndarray) -> np.ndarray:
    if theta.shape != (chain.n_theta,):
        raise ValueError(f"theta must have shape ({chain.n_theta},), got {theta.shape}")
    return theta.reshape(len(chain.bodies), 4)


def _theta(chain: ClosedChain, theta: np.ndarray | None) -> tuple[np.ndarray, bytes]:
    """theta as a float array (default nominal) and the key of its terms."""
    th = chain.theta_nominal if theta is None else theta
    if type(th) is not np.ndarray or th.dtype != np.float64:
        th = np.asarray(th, dtype=float)
    return th, th.tobytes()


def _block_diagonal(chain: ClosedChain, blocks: Iterable[np.ndarray]) -> np.ndarray:
    """The n x n matrix with each body's block at its coordinates."""
    out = np.zeros((chain.n, chain.n))
    for sl, block in zip(chain.slices, blocks, strict=True):
        out[sl, sl] = block
    return out


def _once_per_theta(name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """The decorated term is kept in the state under ``name`` per theta: computed on its first
    request for a theta (default nominal, which the term receives resolved), then returned."""
    def wrap(compute: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(compute)
        def term(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None) -> Any:
            th, key = _theta(chain, theta)
            return state.term(chain, (name, key), compute, th)
        return term
    return wrap


@_once_per_theta("M")
def mass_matrix(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None
                ) -> np.ndarray:
    """M = int J^T M_s J dX (eq. 13), block diagonal over bodies."""
    op = chain.backend_module.body_mass
    return _block_diagonal(chain, (
        op(bk.quadrature_terms.J, bk.body.quad_w, screw_inertia(th_b))
        for bk, th_b in zip(state.bodies, _per_body(chain, theta), strict=True)))


@_once_per_theta("C")
def coriolis_matrix(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None
                    ) -> np.ndarray:
    """C = int J^T (M_s Jdot - Abar(M_s eta) J) dX: the paper's C qdot, and Lemma 2 holds."""
    op = chain.backend_module.body_coriolis
    return _block_diagonal(chain, (
        op(bk.quadrature_terms.J, bk.quadrature_terms.Jdot, bk.body.quad_w,
           screw_inertia(th_b), bk.qd)
        for bk, th_b in zip(state.bodies, _per_body(chain, theta), strict=True)))


@_once_per_theta("Cqd")
def coriolis_force(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None
                   ) -> np.ndarray:
    """C qdot."""
    return coriolis_matrix(chain, state, theta) @ state.qd


@_once_per_theta("Fg")
def gravity_force(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None
                  ) -> np.ndarray:
    """F_g = int J^T M_s Ad_g^-1 G dX (eq. 31) with G = [0; gravity]."""
    op = chain.backend_module.body_gravity
    return np.concatenate([
        op(bk.quadrature_terms.J, bk.quadrature_terms.R, bk.body.quad_w, th_b[3], chain.gravity)
        for bk, th_b in zip(state.bodies, _per_body(chain, theta), strict=True)])


@_once_per_theta("f")
def free_force(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None
               ) -> np.ndarray:
    """F_g - K q - D qdot - C qdot: every generalized force but the inputs and A^T lambda."""
    return (gravity_force(chain, state, theta) - chain.K @ state.q - chain.D @ state.qd
            - coriolis_force(chain, state, theta))


@_once_per_theta("U")
def potential_energy(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None
                     ) -> float:
    """Elastic 1/2 q^T K q plus gravity -int rho A gravity . p dX."""
    U = 0.5 * float(state.q @ chain.K @ state.q)
    for bk, th_b in zip(state.bodies, _per_body(chain, theta), strict=True):
        p = bk.G[1:-1, :3, 3]
        U -= th_b[3] * float(bk.body.quad_w @ (p @ chain.gravity))
    return U


def kinetic_energy(chain: ClosedChain, state: ChainState, theta: np.ndarray | None = None
                   ) -> float:
    """1/2 qdot^T M qdot."""
    return float(0.5 * state.qd @ mass_matrix(chain, state, theta) @ state.qd)


def _regressor(chain: ClosedChain, state: ChainState, qd_r: np.ndarray, qdd_r: np.ndarray
               ) -> np.ndarray:
    Y = np.zeros((chain.n, chain.n_theta))
    op = chain.backend_module.body_regressor
    for i, (bk, sl) in enumerate(zip(state.bodies, chain.slices, strict=True)):
        quad = bk.quadrature_terms
        Y[sl, 4 * i:4 * i + 4] = op(quad.J, quad.Jdot, quad.R, bk.body.quad_w, bk.qd,
                                    qd_r[sl], qdd_r[sl], chain.gravity)
    return Y


def regressor(chain: ClosedChain, state: ChainState, qd_r: np.ndarray, qdd_r: np.ndarray
              ) -> np.ndarray:
    """Y(q, qdot, qdot_r, qddot_r) with Y theta = M qddot_r + C(q, qdot) qdot_r - F_g.

    (eqs. 29-33, with the Lemma-2 factorization of C.)
    """
    key = np.asarray(qd_r, dtype=float).tobytes() + np.asarray(qdd_r, dtype=float).tobytes()
    return state.term(chain, ("Y", key), _regressor, qd_r, qdd_r)


@dataclass
class Accelerations:
    qdd: np.ndarray
    multipliers: np.ndarray
    constraint_error: np.ndarray


def accelerations(chain: ClosedChain, state: ChainState, theta: np.ndarray | None,
                  force: np.ndarray, baumgarte_time: float) -> Accelerations:
    """qddot and the multipliers of M qdd + C qd + K q + D qd = F_g + force + A^T lambda with
    A qdd + Adot qd + 2/T A qd + e/T^2 = 0 (T = baumgarte_time), by linalg.kkt_accelerations
    (the one KKT solve, also without constraints)."""
    M = mass_matrix(chain, state, theta)
    f = free_force(chain, state, theta) + force
    con = constraints(chain, state)
    c = np.ascontiguousarray
    qdd, lam = linalg.kkt_accelerations(c(M, dtype=float), c(f, dtype=float),
                                        c(con.A, dtype=float), c(con.Adot_qd, dtype=float),
                                        c(con.e, dtype=float), c(state.qd, dtype=float),
                                        float(baumgarte_time))
    return Accelerations(qdd, lam, con.e)
