"""The compiled backend of ClosedChain: backend_reference's functions on fast.py's kernels.

Importing it needs numba (fast.py); the arguments are made contiguous here, so ClosedChain passes
the same slices to either backend.
"""

from __future__ import annotations

import numpy as np

from . import fast
from .body import Body
from .kinematics import BodyKinematics

NAME = "fast"

_c = np.ascontiguousarray


def body_kinematics(body: Body, q: np.ndarray, qd: np.ndarray) -> BodyKinematics:
    """g, J, Jdot at the body's nodes (fast.body_kinematics)."""
    qb, qdb = _c(q), _c(qd)
    G, J, Jd = fast.body_kinematics(body.free_base, body.base_pose, body.phi_zanna, body.steps,
                                    qb, qdb)
    return BodyKinematics(body, qb, qdb, G, J, Jd)


def body_mass(J: np.ndarray, w: np.ndarray, ms: np.ndarray) -> np.ndarray:
    return fast.body_mass(J, w, ms)


def body_coriolis(J: np.ndarray, Jd: np.ndarray, w: np.ndarray, ms: np.ndarray,
                  qd: np.ndarray) -> np.ndarray:
    return fast.body_coriolis(J, Jd, w, ms, _c(qd))


def body_gravity(J: np.ndarray, R: np.ndarray, w: np.ndarray, rho_A: float,
                 gravity: np.ndarray) -> np.ndarray:
    return fast.body_gravity(J, R, w, rho_A, gravity)


def body_regressor(J: np.ndarray, Jd: np.ndarray, R: np.ndarray, w: np.ndarray, qd: np.ndarray,
                   qdr: np.ndarray, qddr: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    return fast.body_regressor(J, Jd, R, w, _c(qd), _c(qdr), _c(qddr), gravity)


def joint_error(g_a: np.ndarray, g_off: np.ndarray, g_b: np.ndarray) -> np.ndarray:
    return fast.joint_error(g_a, g_off, _c(g_b))


def tendon_length_change(phi_quad: np.ndarray, w: np.ndarray, q_s: np.ndarray, r: np.ndarray
                         ) -> tuple[float, np.ndarray]:
    return fast.tendon_length_change(phi_quad, w, _c(q_s), r)
