"""Linearised natural frequencies of the closed chain about an equilibrium.

About an equilibrium (q*, lambda*) the motion stays on the constraint manifold, so with N a basis
of the null space of A(q*) the small oscillations obey (N^T M N) x'' + (N^T K_t N) x = 0, where the
tangent stiffness K_t = -d/dq [F_g + tau - K q + A^T lambda*] includes the geometric stiffness of
gravity, tendon loads and the loop reactions.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .chain import ClosedChain
from .constraints import constraints
from .dynamics import mass_matrix
from .state import ChainState
from .statics import equilibrium_residual


def tangent_stiffness(chain: ClosedChain, q: np.ndarray, multipliers: np.ndarray,
                      tensions: np.ndarray | None = None, theta: np.ndarray | None = None,
                      step: float = 1e-7) -> np.ndarray:
    """K_t by central differences of the static force balance (symmetrised)."""
    u = np.zeros(len(chain.actuated)) if tensions is None else np.asarray(tensions, float)
    n = chain.n
    Kt = np.zeros((n, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = step
        rp, _ = equilibrium_residual(chain, q + dq, multipliers, u, theta=theta)
        rm, _ = equilibrium_residual(chain, q - dq, multipliers, u, theta=theta)
        Kt[:, i] = -(rp[:n] - rm[:n]) / (2.0 * step)
    return 0.5 * (Kt + Kt.T)


def natural_frequencies(chain: ClosedChain, q: np.ndarray, multipliers: np.ndarray,
                        theta: np.ndarray | None = None, tensions: np.ndarray | None = None
                        ) -> np.ndarray:
    """Frequencies (Hz, ascending) of the constrained linearisation about (q, multipliers)."""
    state = ChainState(chain, q)
    M = mass_matrix(chain, state, theta)
    Kt = tangent_stiffness(chain, q, multipliers, tensions, theta)
    if chain.n_c:
        N = sla.null_space(constraints(chain, state).A)
    else:
        N = np.eye(chain.n)
    Mr = N.T @ M @ N
    Kr = N.T @ Kt @ N
    eig = sla.eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T), eigvals_only=True)
    if eig[0] < -1e-9 * max(abs(eig[-1]), 1.0):
        raise ValueError(f"the equilibrium is unstable (tangent stiffness eigenvalue {eig[0]:.3e})")
    return np.sqrt(np.clip(eig, 0.0, None)) / (2.0 * np.pi)
