"""The chain's free motion with its tendon displacements held: the rig's plant under servos.

With every actuated tendon's displacement S held (position-controlled servos and stiff
tendons) and the loops closed (A qdot = 0), the chain keeps n - n_c - m directions of its own,
the null space N of [A; dS/dq]: one on the rig (16 coordinates, 12 constraints, 3 tendons).
About a state q its linearized free motion is the generalized eigenproblem
N^T K_t N v = w^2 N^T M N v, with K_t = -d(F_g - K q)/dq the tangent stiffness (gravity's
included, by central differences) and the damping ratio of each mode from N^T D N. Nothing acts
along these directions but gravity and the chain's elasticity, so a command that moves the
servos fast rings them (model_source.py shapes its displacements not to).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl

from .chain import ClosedChain
from .constraints import constraints
from .dynamics import free_force, mass_matrix
from .state import ChainState
from .tendons import tendons

#: rad of the central differences of the free force (its curvature over them is below 1e-9)
_STEP = 1e-7


@dataclass(frozen=True)
class HeldMode:
    """One mode of the held chain: frequency [Hz], damping ratio, shape (n,)."""

    frequency: float
    damping_ratio: float
    shape: np.ndarray


def held_modes(chain: ClosedChain, q: np.ndarray, theta: np.ndarray | None = None
               ) -> list[HeldMode]:
    """The modes of the chain at q (an equilibrium) with the actuated tendons held, lowest
    first; [] when nothing is left free. theta: the inertia (default nominal)."""
    th = chain.theta_nominal if theta is None else np.asarray(theta, dtype=float)
    q = np.asarray(q, dtype=float)
    n = chain.n
    state = ChainState(chain, q)
    held = np.vstack([constraints(chain, state).A, tendons(chain, state).dS])
    N = sl.null_space(held)
    if N.shape[1] == 0:
        return []
    Kt = np.zeros((n, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = _STEP
        Kt[:, i] = -(free_force(chain, ChainState(chain, q + dq), th)
                     - free_force(chain, ChainState(chain, q - dq), th)) / (2 * _STEP)
    Kn = N.T @ (0.5 * (Kt + Kt.T)) @ N
    Mn = N.T @ mass_matrix(chain, state, th) @ N
    Dn = N.T @ np.asarray(chain.D, dtype=float) @ N
    w2, V = sl.eigh(Kn, Mn)
    modes = []
    for k in range(len(w2)):
        w = float(np.sqrt(max(w2[k], 0.0)))
        v = V[:, k]
        zeta = float(v @ Dn @ v / (2.0 * w)) if w > 0.0 else 0.0
        modes.append(HeldMode(w / (2.0 * np.pi), zeta, N @ v))
    return modes
