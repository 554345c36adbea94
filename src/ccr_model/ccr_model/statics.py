"""Static equilibrium of the closed chain under gravity and tendon tensions.

Solves F_g(q) + B(q) u - K q + A(q)^T lambda = 0 and e(q) = 0 (the paper's Eq. (19)
at rest) for q and the multipliers lambda (the loops' internal reaction wrenches) with Newton's
method (Jacobian by central differences in q, exact in lambda) and a backtracking line search.
A chain whose loops are not closed in the reference configuration is assembled by continuation:
each joint's target pose moves from where the joint is at q = 0 to its real offset while gravity
and tensions are ramped up, the equilibrium being tracked along the way.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import se3
from .chain import ClosedChain
from .constraints import constraints
from .dynamics import gravity_force
from .state import ChainState
from .tendons import tendon_force

#: weight of the constraint rows (m, rad) against the force rows (N, N m) in the merit function
_CONSTRAINT_WEIGHT = 1.0


class EquilibriumError(RuntimeError):
    """The equilibrium solve did not converge; the message says how far it got."""


@dataclass
class Equilibrium:
    q: np.ndarray
    multipliers: np.ndarray
    residual: float
    iterations: int


def equilibrium_residual(chain: ClosedChain, q: np.ndarray, lam: np.ndarray,
                         tensions: np.ndarray, gravity_scale: float = 1.0,
                         theta: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """[F_g + tau - K q + A^T lambda; e] and A at q (gravity with the parameters theta)."""
    state = ChainState(chain, q)
    con = constraints(chain, state)
    F = gravity_scale * gravity_force(chain, state, theta) - chain.K @ q + con.A.T @ lam
    if len(tensions):
        F += tendon_force(chain, state, tensions)
    return np.concatenate([F, _CONSTRAINT_WEIGHT * con.e]), con.A


def _newton(chain: ClosedChain, q: np.ndarray, lam: np.ndarray, tensions: np.ndarray,
            gravity_scale: float, tol: float, max_iter: int, theta: np.ndarray | None,
            fd_step: float = 1e-7) -> tuple[np.ndarray, np.ndarray, float, int, bool]:
    n, nc = chain.n, chain.n_c

    def residual(qq: np.ndarray, ll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return equilibrium_residual(chain, qq, ll, tensions, gravity_scale, theta)

    r, A = residual(q, lam)
    norm = float(np.linalg.norm(r))
    for it in range(1, max_iter + 1):
        if norm < tol:
            return q, lam, norm, it - 1, True
        Jac = np.zeros((n + nc, n + nc))
        for i in range(n):
            dq = np.zeros(n)
            dq[i] = fd_step
            rp, _ = residual(q + dq, lam)
            rm, _ = residual(q - dq, lam)
            Jac[:, i] = (rp - rm) / (2.0 * fd_step)
        Jac[:n, n:] = A.T
        try:
            step = np.linalg.solve(Jac, -r)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(Jac, -r, rcond=None)[0]
        alpha = 1.0
        while alpha > 1e-4:
            q_new, lam_new = q + alpha * step[:n], lam + alpha * step[n:]
            r_new, A_new = residual(q_new, lam_new)
            norm_new = float(np.linalg.norm(r_new))
            if norm_new < (1.0 - 1e-4 * alpha) * norm:
                break
            alpha *= 0.5
        else:
            return q, lam, norm, it, False
        q, lam, r, A, norm = q_new, lam_new, r_new, A_new, norm_new
    return q, lam, norm, max_iter, norm < tol


def _rotation_path(R0: np.ndarray, R1: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """Rotation vector w (in R0's frame) with R1 = R0 exp(w^).

    At a half turn the axis sign is free; it is chosen so that the frame's x axis starts turning
    toward the direction in which the frame travels (the way a rod would bend to close the loop).
    """
    Rrel = R0.T @ R1
    w = se3.log_so3(Rrel)
    theta = float(np.linalg.norm(w))
    if np.pi - theta < 1e-6:
        if (np.cross(w, [1.0, 0.0, 0.0]) @ (R0.T @ toward)) < 0.0:
            w = -w
    return w


class _Assembly:
    """Joint targets moving from their q = 0 poses to the real ones as s goes 0 -> 1."""

    def __init__(self, chain: ClosedChain) -> None:
        self.chain = chain
        state = ChainState(chain, np.zeros(chain.n))
        self.paths = []
        for joint in chain.joints:
            g_a = state.end_state(joint.a).g
            if joint.b is None:
                start, target = g_a @ joint.offset, joint.world_pose
            else:
                g_b = state.end_state(joint.b).g
                start, target = se3.inv(g_a) @ g_b, joint.offset
            travel = target[:3, 3] - start[:3, 3]
            w = _rotation_path(start[:3, :3], target[:3, :3], travel)
            self.paths.append((start, target, w))

    def needed(self, tol: float = 1e-9) -> bool:
        return any(np.abs(se3.log_se3(se3.inv(s) @ t)).max() > tol for s, t, _ in self.paths)

    def chain_at(self, s: float) -> ClosedChain:
        joints = []
        for joint, (start, target, w) in zip(self.chain.joints, self.paths, strict=True):
            g = np.eye(4)
            g[:3, :3] = start[:3, :3] @ se3.exp_se3(np.concatenate([s * w, np.zeros(3)]))[:3, :3]
            g[:3, 3] = (1.0 - s) * start[:3, 3] + s * target[:3, 3]
            joints.append(dataclasses.replace(joint, world_pose=g) if joint.b is None
                          else dataclasses.replace(joint, offset=g))
        return self.chain.replace(joints=joints)


def solve_equilibrium(chain: ClosedChain, tensions: np.ndarray | None = None,
                      q0: np.ndarray | None = None, tol: float = 1e-9, max_iter: int = 30,
                      theta: np.ndarray | None = None) -> Equilibrium:
    """Equilibrium q, multipliers and residual norm; raises EquilibriumError if not converged.

    theta (default nominal) sets the weight through rho A (a plant with scaled inertia).

    With q0 given, Newton starts there; otherwise the chain is assembled from q = 0 by
    continuation (joint targets, gravity and tensions ramped together).
    """
    u = np.zeros(len(chain.actuated)) if tensions is None else np.asarray(tensions, dtype=float)
    if u.shape != (len(chain.actuated),):
        raise ValueError(f"expected {len(chain.actuated)} tensions, got shape {u.shape}")
    lam = np.zeros(chain.n_c)
    if q0 is not None:
        q, lam, res, it, ok = _newton(chain, np.asarray(q0, float), lam, u, 1.0, tol, max_iter,
                                      theta)
        if ok:
            return Equilibrium(q, lam, res, it)
    q = np.zeros(chain.n)
    assembly = _Assembly(chain)
    s, ds, total = 0.0, 0.25, 0
    while s < 1.0:
        s_next = min(1.0, s + ds)
        staged = assembly.chain_at(s_next) if assembly.needed() else chain
        q_try, lam_try, res, it, ok = _newton(staged, q, lam, s_next * u, s_next,
                                              tol if s_next == 1.0 else 1e-6, max_iter, theta)
        total += it
        if ok:
            q, lam, s = q_try, lam_try, s_next
            ds = min(0.5, 1.5 * ds)
        else:
            ds *= 0.5
            if ds < 1e-3:
                raise EquilibriumError(
                    f"equilibrium continuation stalled at s = {s:.4f} (residual {res:.3e} after "
                    f"{total} Newton iterations); check the joints, the loads and the bases")
    return Equilibrium(q, lam, res, total)
