"""The plain-numpy backend of ClosedChain: per-body terms, the test oracle of backend_fast.

backend_fast defines the same functions with the same signatures on the compiled kernels of
ccr_model.fast; a ClosedChain holds one of the two modules, and the algorithms (kinematics,
dynamics, constraints, tendons) call nothing else for these terms.
"""

from __future__ import annotations

import numpy as np

from . import se3
from .body import Body
from .kinematics import BodyKinematics
from .kinematics import body_kinematics as _body_kinematics

NAME = "reference"

#: Rows of the screw inertia that each inertial parameter scales (selectors E_x, E_y, E_z, E_A).
PARAMETER_ROWS: tuple[tuple[int, ...], ...] = ((0,), (1,), (2,), (3, 4, 5))


def body_kinematics(body: Body, q: np.ndarray, qd: np.ndarray) -> BodyKinematics:
    """g, J, Jdot at the body's nodes (kinematics.body_kinematics)."""
    return _body_kinematics(body, q, qd)


def body_mass(J: np.ndarray, w: np.ndarray, ms: np.ndarray) -> np.ndarray:
    """int J^T M_s J dX over the quadrature points."""
    return np.einsum("q,qak,a,qal->kl", w, J, ms, J)


def body_coriolis(J: np.ndarray, Jd: np.ndarray, w: np.ndarray, ms: np.ndarray,
                  qd: np.ndarray) -> np.ndarray:
    """int J^T (M_s Jdot - Abar(M_s eta) J) dX."""
    block = np.einsum("q,qak,a,qal->kl", w, J, ms, Jd)
    for k in range(len(w)):
        mu = ms * (J[k] @ qd)
        block -= w[k] * J[k].T @ se3.abar(mu) @ J[k]
    return block


def body_gravity(J: np.ndarray, R: np.ndarray, w: np.ndarray, rho_A: float,
                 gravity: np.ndarray) -> np.ndarray:
    """rho A int J_v^T R^T gravity dX."""
    a_local = np.einsum("qji,j->qi", R, gravity)  # R^T gravity per point
    return rho_A * np.einsum("q,qak,qa->k", w, J[:, 3:], a_local)


def body_regressor(J: np.ndarray, Jd: np.ndarray, R: np.ndarray, w: np.ndarray, qd: np.ndarray,
                   qdr: np.ndarray, qddr: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """The body's 4 regressor columns: Y_b theta_b = M qddot_r + C qdot_r - F_g."""
    eta = J @ qd  # (N, 6)
    beta = J @ qdr
    alpha = J @ qddr + Jd @ qdr
    alpha[:, 3:] -= np.einsum("qji,j->qi", R, gravity)
    # Z[:, :, p]: the wrench per point that parameter p multiplies
    Z = np.zeros((len(w), 6, 4))
    for p, rows in enumerate(PARAMETER_ROWS):
        sel = np.zeros(6)
        sel[list(rows)] = 1.0
        mu = eta * sel
        # -Abar(mu) beta = [-(mu_w x b_w + mu_v x b_v); -(mu_v x b_w)]
        Z[:, :, p] = alpha * sel
        Z[:, :3, p] -= np.cross(mu[:, :3], beta[:, :3]) + np.cross(mu[:, 3:], beta[:, 3:])
        Z[:, 3:, p] -= np.cross(mu[:, 3:], beta[:, :3])
    return np.einsum("q,qak,qap->kp", w, J, Z)


def joint_error(g_a: np.ndarray, g_off: np.ndarray, g_b: np.ndarray) -> np.ndarray:
    """e = log(g_b^-1 g_a g_off)."""
    return se3.log_se3(se3.inv(g_b) @ g_a @ g_off)


def tendon_length_change(phi_quad: np.ndarray, w: np.ndarray, q_s: np.ndarray, r: np.ndarray
                         ) -> tuple[float, np.ndarray]:
    """S = -int (|v + k x r| - 1) dX and dS/dq_strain of a tendon routed straight at r."""
    xi = phi_quad @ q_s  # (N, 6)
    xi[:, 3] += 1.0
    path = xi[:, 3:] + np.cross(xi[:, :3], r)
    length = np.sqrt(np.einsum("qi,qi->q", path, path))
    tangent = path / length[:, None]
    S = -float(w @ (length - 1.0))
    wrench = np.concatenate([np.cross(r, tangent), tangent], axis=1)  # (N, 6)
    grad = -np.einsum("q,qa,qak->k", w, wrench, phi_quad)
    return S, grad
