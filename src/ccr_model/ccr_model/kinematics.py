"""GVS kinematics: a body's poses g(X), Jacobians J(q, X) and their rates along the backbone, and
the chain's (every body by the chain's backend: what a ChainState holds).

Between nodes the strain is integrated with the fourth-order Zanna/Magnus step
  Omega = h/2 (xi1 + xi2) + sqrt(3) h^2 / 12 ad_xi1 xi2,   g(X + h) = g(X) exp(Omega^),
and the Jacobian of the paper's Eq. (7) follows the recursion
  J(X + h) = Ad_{exp(Omega)}^-1 J(X) + T(Omega) dOmega/dq,
with T the right-trivialised tangent operator (se3.tangent).
Jdot is the time derivative of the same recursion along qdot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from . import se3
from .body import XI_STAR, ZANNA_C, Body

if TYPE_CHECKING:
    from .chain import ClosedChain

_MAGNUS = np.sqrt(3.0) / 12.0


def magnus_increment(h: float, xi1: np.ndarray, xi2: np.ndarray) -> np.ndarray:
    """Fourth-order Magnus increment from the strains at the two Zanna points."""
    return 0.5 * h * (xi1 + xi2) + _MAGNUS * h * h * (se3.ad(xi1) @ xi2)


def integrate_pose(xi: Callable[[float], np.ndarray], length: float, n_steps: int,
                   g0: np.ndarray | None = None) -> np.ndarray:
    """g(length) for a strain field xi(X) with n_steps uniform Magnus steps (order study)."""
    g = np.eye(4) if g0 is None else g0.copy()
    h = length / n_steps
    for k in range(n_steps):
        X0 = k * h
        g = g @ se3.exp_se3(magnus_increment(h, xi(X0 + ZANNA_C[0] * h), xi(X0 + ZANNA_C[1] * h)))
    return g


@dataclass
class NodeState:
    """Pose, body Jacobian (6 x ndof of the body) and its time derivative at one X."""

    g: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray


def _step(state: NodeState, h: float, phi1: np.ndarray, phi2: np.ndarray, q_s: np.ndarray,
          qd_s: np.ndarray, n_base: int) -> NodeState:
    """Advance g, J, Jdot over one Magnus step of length h."""
    xi1 = phi1 @ q_s + XI_STAR
    xi2 = phi2 @ q_s + XI_STAR
    a1 = se3.ad(xi1)
    a2 = se3.ad(xi2)
    c = _MAGNUS * h * h
    Omega = 0.5 * h * (xi1 + xi2) + c * (a1 @ xi2)
    S = 0.5 * h * (phi1 + phi2) + c * (a1 @ phi2 - a2 @ phi1)  # dOmega/dq_strain
    Sdot = c * (se3.ad(phi1 @ qd_s) @ phi2 - se3.ad(phi2 @ qd_s) @ phi1)
    Omega_dot = S @ qd_s
    T, Tdot = se3.tangent_and_rate(Omega, Omega_dot)
    E = se3.exp_se3(Omega)
    AdEi = se3.Ad_inv(E)
    J_moved = AdEi @ state.J
    J = J_moved.copy()
    J[:, n_base:] += T @ S
    # d/dt Ad_{E^-1} = -ad_{T Omega_dot} Ad_{E^-1}
    Jdot = AdEi @ state.Jdot - se3.ad(T @ Omega_dot) @ J_moved
    Jdot[:, n_base:] += Tdot @ S + T @ Sdot
    return NodeState(state.g @ E, J, Jdot)


class QuadratureTerms(NamedTuple):
    """A body's kinematics at its quadrature points (the nodes between base and tip)."""

    J: np.ndarray  # (N, 6, ndof)
    Jdot: np.ndarray  # (N, 6, ndof)
    R: np.ndarray  # (N, 3, 3) rotations, contiguous


@dataclass
class BodyKinematics:
    """Kinematics of one body at its nodes [base, quadrature points..., tip].

    G (nodes, 4, 4) world poses, J and Jdot (nodes, 6, ndof) body Jacobians and their rates.
    """

    body: Body
    q: np.ndarray
    qd: np.ndarray
    G: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray

    def node(self, k: int) -> NodeState:
        return NodeState(self.G[k], self.J[k], self.Jdot[k])

    @cached_property
    def quadrature_terms(self) -> QuadratureTerms:
        """J, Jdot and R at the quadrature points, built once: every dynamic term of the state
        integrates over them (one cached attribute: each costs a lock on first access)."""
        return QuadratureTerms(self.J[1:-1], self.Jdot[1:-1],
                               np.ascontiguousarray(self.G[1:-1, :3, :3]))

    @property
    def nodes(self) -> list[NodeState]:
        return [self.node(k) for k in range(len(self.G))]

    @property
    def quadrature(self) -> list[NodeState]:
        return [self.node(k) for k in range(1, len(self.G) - 1)]

    @property
    def base(self) -> NodeState:
        return self.node(0)

    @property
    def tip(self) -> NodeState:
        return self.node(len(self.G) - 1)

    def at(self, X: float) -> NodeState:
        """g, J, Jdot at any X in [0, L]: one Magnus step from the node below X."""
        body = self.body
        if not 0.0 <= X <= body.length:
            raise ValueError(f"X = {X} outside [0, {body.length}] of body '{body.name}'")
        k = int(np.searchsorted(body.nodes, X + _NODE_TOL, side="right")) - 1
        k = min(k, len(body.nodes) - 1)
        h = X - body.nodes[k]
        if h <= _NODE_TOL:
            return self.node(k)
        X0 = body.nodes[k]
        phi1 = body.basis(X0 + ZANNA_C[0] * h)
        phi2 = body.basis(X0 + ZANNA_C[1] * h)
        nb = body.n_base
        return _step(self.node(k), h, phi1, phi2, self.q[nb:], self.qd[nb:], nb)


#: an X this close to a node is that node (the rod midpoint is a Gauss point)
_NODE_TOL = 1e-12


def chain_kinematics(chain: ClosedChain, q: np.ndarray, qd: np.ndarray) -> list[BodyKinematics]:
    """Kinematics of every body of the chain at (q, qdot) of shape (n,) each, by the chain's
    backend (what a ChainState holds)."""
    if q.shape != (chain.n,) or qd.shape != (chain.n,):
        raise ValueError(f"q and qdot must have shape ({chain.n},), got {q.shape}, {qd.shape}")
    op = chain.backend_module.body_kinematics
    return [op(b, q[sl], qd[sl]) for b, sl in zip(chain.bodies, chain.slices, strict=True)]


def body_kinematics(body: Body, q: np.ndarray, qd: np.ndarray) -> BodyKinematics:
    """Kinematics of body at its coordinates q (ndof,) and rates qd (reference implementation)."""
    nb = body.n_base
    J0 = np.zeros((6, body.ndof))
    Jd0 = np.zeros((6, body.ndof))
    if body.free_base:
        # free base: g0 = g_init exp(psi^), whose body twist is T(psi) psi_dot
        psi, psid = q[:6], qd[:6]
        T, Tdot = se3.tangent_and_rate(psi, psid)
        g0 = body.base_pose @ se3.exp_se3(psi)
        J0[:, :6] = T
        Jd0[:, :6] = Tdot
    else:
        g0 = body.base_pose.copy()
    state = NodeState(g0, J0, Jd0)
    nodes = [state]
    q_s, qd_s = q[nb:], qd[nb:]
    for k, h in enumerate(body.steps):
        state = _step(state, float(h), body.phi_zanna[k, 0], body.phi_zanna[k, 1], q_s, qd_s, nb)
        nodes.append(state)
    return BodyKinematics(body, q, qd, np.array([s.g for s in nodes]),
                          np.array([s.J for s in nodes]), np.array([s.Jdot for s in nodes]))
