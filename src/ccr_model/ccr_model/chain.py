"""The closed chain: bodies with fixed or free bases, loop-closing joints, tendons, a task point.

Bodies are open chains of their own (a base is a fixed pose or a free 6-DOF base), so M, K and D
are block diagonal and every body's Jacobian has non-zero columns only in its own coordinates;
the loops are closed by the Pfaffian constraints A(q) qdot = 0 (eq. 15).
All terms that carry the screw inertia are linear in theta = [rho Jx, rho Jy, rho Jz, rho A] per
body (eq. 28); they are evaluated from one kinematics pass for any theta.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from . import backend_fast, backend_reference, se3
from .backend_reference import PARAMETER_ROWS
from .body import Body, frozen_array
from .fast.packed import PackedChain
from .kinematics import BodyKinematics, NodeState
from .state import ChainState

BACKENDS = ("fast", "reference")

PARAMETER_NAMES: tuple[str, ...] = ("rho_Jx", "rho_Jy", "rho_Jz", "rho_A")

__all__ = ["BACKENDS", "PARAMETER_NAMES", "PARAMETER_ROWS", "BodyEnd", "ChainState",
           "ClosedChain", "ConstraintRankError", "FixedJoint", "FrozenChainError", "TaskPoint",
           "Tendon", "UnseatedBaseError", "seat_free_bases"]


def backend_module(name: str) -> ModuleType:
    """The backend module of a name in BACKENDS."""
    if name == "reference":
        return backend_reference
    if name == "fast":
        return backend_fast
    raise ValueError(f"backend '{name}' unavailable (choose from {BACKENDS})")


class UnseatedBaseError(ValueError):
    """A free base has no initial pose and no joint to seat it on."""

    def __init__(self, body: int, message: str) -> None:
        super().__init__(message)
        self.body = body


class ConstraintRankError(RuntimeError):
    """The constraint Jacobian A lost row rank: the projector of Lemma 1 is undefined."""


@dataclass(frozen=True)
class BodyEnd:
    body: int  # index into ClosedChain.bodies
    end: str  # "base" or "tip"


@dataclass(frozen=True, eq=False)
class FixedJoint:
    """Fixed joint: frame b coincides with frame a composed with the offset, g_b = g_a g_off.

    b is a body end or the world (then world_pose is g_b). Constraint rows
    A_i = Ad_{g_off^-1} J_a - J_b (eq. 18 with B_p = I6), position error
    e_i = log(g_b^-1 g_a g_off), whose rate is A_i qdot on the constraint manifold.
    Immutable: a moved joint is dataclasses.replace(joint, offset=...).
    """

    a: BodyEnd
    b: BodyEnd | None
    offset: np.ndarray = field(default_factory=lambda: np.eye(4))
    world_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", frozen_array(self.offset))
        object.__setattr__(self, "world_pose", frozen_array(self.world_pose))
        #: Ad_{g_off^-1}
        object.__setattr__(self, "Ad_offset_inv", frozen_array(se3.Ad_inv(self.offset)))


@dataclass(frozen=True, eq=False)
class Tendon:
    """A straight-routed tendon (or a signed antagonistic pair) at a section offset (y, z)."""

    name: str
    body: int
    offset: np.ndarray  # (y, z) in the section, m
    paired: bool = True
    actuated: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", frozen_array(self.offset))
        object.__setattr__(self, "r", frozen_array([0.0, self.offset[0], self.offset[1]]))


@dataclass(frozen=True)
class TaskPoint:
    body: int
    X: float


class FrozenChainError(AttributeError):
    """A ClosedChain is immutable: build a variant with replace / with_backend / ..."""


class ClosedChain:
    """Closed chain of Cosserat rods with the GVS model of the paper (Section III).

    The model: immutable after construction (attributes frozen, arrays read-only), so its packed
    copy (pack) is built once and cannot go stale. Variants are new chains: replace(**changes),
    with_backend(name), with_task_point(body, X). The per-state data live in ChainState
    (kinematics(q, qd)). The backend ('fast' or 'reference') is chosen once: the chain holds
    its module (backend_fast or backend_reference) and calls it for every per-body term.
    """

    def __init__(self, bodies: Iterable[Body], joints: Iterable[FixedJoint],
                 tendons: Iterable[Tendon], task_point: TaskPoint, gravity: np.ndarray,
                 backend: str | None = None) -> None:
        put = self._put
        bodies = tuple(bodies)
        put("bodies", bodies)
        put("joints", tuple(joints))
        put("tendons", tuple(tendons))
        put("task_point", task_point)
        put("gravity", frozen_array(gravity))
        sizes = [b.ndof for b in bodies]
        starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        put("slices", tuple(slice(int(starts[i]), int(starts[i + 1]))
                            for i in range(len(bodies))))
        put("n", int(starts[-1]))
        put("n_c", 6 * len(self.joints))
        put("n_theta", 4 * len(bodies))
        put("theta_nominal", frozen_array(np.concatenate([b.theta() for b in bodies])))
        K = np.zeros((self.n, self.n))
        D = np.zeros((self.n, self.n))
        for b, sl in zip(bodies, self.slices, strict=True):
            K[sl, sl] = b.stiffness_matrix()
            D[sl, sl] = b.damping_matrix()
        put("K", frozen_array(K))
        put("D", frozen_array(D))
        #: indices of the actuated tendons (an index array: rows of dS/dq select with it)
        put("actuated", frozen_array([i for i, t in enumerate(self.tendons) if t.actuated],
                                     dtype=int))
        name = "fast" if backend is None else backend
        put("backend_module", backend_module(name))
        put("backend", name)
        put("_packed", None)

    def _put(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise FrozenChainError(
            f"ClosedChain is immutable: cannot set '{name}' (build a variant with "
            "chain.replace(...), chain.with_backend(...) or chain.with_task_point(...))")

    def __delattr__(self, name: str) -> None:
        raise FrozenChainError(f"ClosedChain is immutable: cannot delete '{name}'")

    # ------------------------------------------------------------------ variants
    def replace(self, **changes: Any) -> ClosedChain:
        """A new chain with some constructor arguments changed (bodies, joints, tendons,
        task_point, gravity, backend), like dataclasses.replace."""
        fields = ("bodies", "joints", "tendons", "task_point", "gravity", "backend")
        unknown = set(changes) - set(fields)
        if unknown:
            raise TypeError(f"ClosedChain.replace: unknown field(s) {sorted(unknown)} "
                            f"(expected some of {fields})")
        args = {f: changes.get(f, getattr(self, f)) for f in fields}
        return ClosedChain(**args)

    def with_backend(self, backend: str) -> ClosedChain:
        """The same chain evaluated by another backend ('fast' or 'reference')."""
        return self.replace(backend=backend)

    def with_task_point(self, body: int | None = None, X: float | None = None) -> ClosedChain:
        """The same chain with the task point moved (body index, arc length X in m)."""
        tp = self.task_point
        body = tp.body if body is None else int(body)
        X = tp.X if X is None else float(X)
        if not 0 <= body < len(self.bodies):
            raise ValueError(f"task point body {body} outside 0..{len(self.bodies) - 1}")
        if not 0.0 <= X <= self.bodies[body].length:
            raise ValueError(f"task point X = {X} m outside [0, {self.bodies[body].length}] of "
                             f"body '{self.bodies[body].name}'")
        return self.replace(task_point=TaskPoint(body, X))

    # ------------------------------------------------------------------ kinematics
    def body_index(self, name: str) -> int:
        for i, b in enumerate(self.bodies):
            if b.name == name:
                return i
        raise KeyError(f"no body named '{name}' (bodies: {[b.name for b in self.bodies]})")

    def kinematics(self, q: np.ndarray, qd: np.ndarray | None = None) -> ChainState:
        """The state (q, qdot): kinematics of every body, evaluated once, and the workspace that
        computes each derived term at most once (ChainState)."""
        return ChainState(self, q, qd)

    def body_kinematics(self, q: np.ndarray, qd: np.ndarray) -> list[BodyKinematics]:
        """Kinematics of every body at (q, qdot) of shape (n,) each (ChainState calls this)."""
        if q.shape != (self.n,) or qd.shape != (self.n,):
            raise ValueError(f"q and qdot must have shape ({self.n},), got {q.shape}, {qd.shape}")
        op = self.backend_module.body_kinematics
        return [op(b, q[sl], qd[sl]) for b, sl in zip(self.bodies, self.slices, strict=True)]

    def _global(self, i: int, local: np.ndarray) -> np.ndarray:
        out = np.zeros(local.shape[:-1] + (self.n,))
        out[..., self.slices[i]] = local
        return out

    def end_state(self, kin: ChainState, end: BodyEnd) -> NodeState:
        bk = kin.bodies[end.body]
        return bk.base if end.end == "base" else bk.tip

    def point(self, kin: ChainState, body: int, X: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World position p of (body, X), its Jacobian dp/dq (3 x n) and Jdot qdot (3,)."""
        st = kin.bodies[body].at(X)
        R = st.g[:3, :3]
        qd = kin.qd[self.slices[body]]
        eta = st.J @ qd
        # pdot = R v, so pddot = R (Jdot qd + J qdd)_v + R (w x v)
        Jp = self._global(body, R @ st.J[3:])
        Jdot_qd = R @ (st.Jdot[3:] @ qd + np.cross(eta[:3], eta[3:]))
        return st.g[:3, 3].copy(), Jp, Jdot_qd

    def task(self, kin: ChainState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Task point x, its Jacobian J (3 x n) and Jdot qdot: the rod midpoint by default."""
        return self.point(kin, self.task_point.body, self.task_point.X)

    # ------------------------------------------------------------------ dynamics
    @staticmethod
    def _quad(bk: BodyKinematics) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """J, Jdot (N, 6, nb), R (N, 3, 3) and weights at the quadrature nodes."""
        return bk.quadrature_terms

    def _split_theta(self, theta: np.ndarray | None) -> np.ndarray:
        theta = self.theta_nominal if theta is None else np.asarray(theta, dtype=float)
        if theta.shape != (self.n_theta,):
            raise ValueError(f"theta must have shape ({self.n_theta},), got {theta.shape}")
        return theta.reshape(len(self.bodies), 4)

    @staticmethod
    def screw_inertia(theta_b: np.ndarray) -> np.ndarray:
        """M_s = theta_x E_x + theta_y E_y + theta_z E_z + theta_A E_A (eq. 28)."""
        return np.array([theta_b[0], theta_b[1], theta_b[2], theta_b[3], theta_b[3], theta_b[3]])

    def mass_matrix(self, kin: ChainState, theta: np.ndarray | None = None) -> np.ndarray:
        """M = int J^T M_s J dX (eq. 13), block diagonal over bodies."""
        th = self._split_theta(theta)
        M = np.zeros((self.n, self.n))
        op = self.backend_module.body_mass
        for i, bk in enumerate(kin.bodies):
            J, _, _, w = self._quad(bk)
            M[self.slices[i], self.slices[i]] = op(J, w, self.screw_inertia(th[i]))
        return M

    def coriolis_matrix(self, kin: ChainState, theta: np.ndarray | None = None) -> np.ndarray:
        """C = int J^T (M_s Jdot - Abar(M_s eta) J) dX: the paper's C qdot, and Lemma 2 holds."""
        th = self._split_theta(theta)
        C = np.zeros((self.n, self.n))
        op = self.backend_module.body_coriolis
        for i, bk in enumerate(kin.bodies):
            J, Jd, _, w = self._quad(bk)
            C[self.slices[i], self.slices[i]] = op(J, Jd, w, self.screw_inertia(th[i]), bk.qd)
        return C

    def gravity_force(self, kin: ChainState, theta: np.ndarray | None = None) -> np.ndarray:
        """F_g = int J^T M_s Ad_g^-1 G dX (eq. 31) with G = [0; gravity]."""
        th = self._split_theta(theta)
        F = np.zeros(self.n)
        op = self.backend_module.body_gravity
        for i, bk in enumerate(kin.bodies):
            J, _, R, w = self._quad(bk)
            F[self.slices[i]] = op(J, R, w, th[i, 3], self.gravity)
        return F

    def regressor(self, kin: ChainState, qd_r: np.ndarray, qdd_r: np.ndarray) -> np.ndarray:
        """Y(q, qdot, qdot_r, qddot_r) with Y theta = M qddot_r + C(q, qdot) qdot_r - F_g.

        (eqs. 29-33, with the Lemma-2 factorization of C.)
        """
        Y = np.zeros((self.n, self.n_theta))
        op = self.backend_module.body_regressor
        for i, bk in enumerate(kin.bodies):
            sl = self.slices[i]
            J, Jd, R, w = self._quad(bk)
            Y[sl, 4 * i:4 * i + 4] = op(J, Jd, R, w, bk.qd, qd_r[sl], qdd_r[sl], self.gravity)
        return Y

    def kinetic_energy(self, kin: ChainState, theta: np.ndarray | None = None) -> float:
        return float(0.5 * kin.qd @ self.mass_matrix(kin, theta) @ kin.qd)

    def potential_energy(self, kin: ChainState, theta: np.ndarray | None = None) -> float:
        """Elastic 1/2 q^T K q plus gravity -int rho A gravity . p dX."""
        th = self._split_theta(theta)
        U = 0.5 * float(kin.q @ self.K @ kin.q)
        for i, bk in enumerate(kin.bodies):
            p = bk.G[1:-1, :3, 3]
            U -= th[i, 3] * float(bk.body.quad_w @ (p @ self.gravity))
        return U

    # ------------------------------------------------------------------ constraints
    def constraints(self, kin: ChainState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A (n_c x n), Adot qdot (n_c,) and the position error e (n_c,)."""
        A = np.zeros((self.n_c, self.n))
        Adot_qd = np.zeros(self.n_c)
        e = np.zeros(self.n_c)
        joint_error = self.backend_module.joint_error
        for j, joint in enumerate(self.joints):
            rows = slice(6 * j, 6 * j + 6)
            sa = self.end_state(kin, joint.a)
            ia = joint.a.body
            Ad_off_inv = joint.Ad_offset_inv
            A[rows, self.slices[ia]] = Ad_off_inv @ sa.J
            Adot_qd[rows] = Ad_off_inv @ (sa.Jdot @ kin.qd[self.slices[ia]])
            if joint.b is None:
                g_b = joint.world_pose
            else:
                sb = self.end_state(kin, joint.b)
                ib = joint.b.body
                A[rows, self.slices[ib]] -= sb.J
                Adot_qd[rows] -= sb.Jdot @ kin.qd[self.slices[ib]]
                g_b = sb.g
            e[rows] = joint_error(sa.g, joint.offset, g_b)
        return A, Adot_qd, e

    @staticmethod
    def projector(A: np.ndarray, rcond: float = 1e-9) -> np.ndarray:
        """P = I - A^+ A (Lemma 1), from the SVD of A; refuses a rank-deficient A."""
        n = A.shape[1]
        if A.shape[0] == 0:
            return np.eye(n)
        _, sv, Vt = np.linalg.svd(A, full_matrices=False)
        if sv[-1] <= rcond * sv[0]:
            raise ConstraintRankError(
                f"constraint Jacobian A ({A.shape[0]}x{n}) lost row rank: singular values "
                f"{sv[0]:.3e} .. {sv[-1]:.3e}; the projector P = I - A^+ A is undefined")
        return np.eye(n) - Vt.T @ Vt

    # ------------------------------------------------------------------ tendons
    def _tendon_length_change(self, kin: ChainState, ti: int, side: float
                              ) -> tuple[float, np.ndarray]:
        """S and dS/dq (n,) of tendon ti routed at offset side * r."""
        t = self.tendons[ti]
        body = self.bodies[t.body]
        sl = self.slices[t.body]
        q_s = kin.q[sl][body.n_base:]
        S, grad = self.backend_module.tendon_length_change(body.phi_quad, body.quad_w, q_s,
                                                           side * t.r)
        dS = np.zeros(self.n)
        dS[sl][body.n_base:] = grad
        return S, dS

    def tendon_geometry(self, kin: ChainState, which: list[int] | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Tendon displacements S (length pulled in, m) and dS/dq (m x n).

        S = -int (|v + k x r| - 1) dX for a tendon routed straight at offset r; the generalized
        force of a tension u is u (dS/dq)^T, so B = (dS/dq)^T (virtual work). For bending-only
        bases the tendon stays parallel to the backbone and S is linear in q: S = r_t int kappa.
        """
        which = self.actuated if which is None else which
        S = np.zeros(len(which))
        dS = np.zeros((len(which), self.n))
        for row, ti in enumerate(which):
            S[row], dS[row] = self._tendon_length_change(kin, ti, 1.0)
        return S, dS

    def tendon_map(self, kin: ChainState) -> np.ndarray:
        """B (n x m) of the actuated tendons: tau = B u (eq. 14)."""
        return self.tendon_geometry(kin)[1].T

    def tendon_force(self, kin: ChainState, u: np.ndarray) -> np.ndarray:
        """Generalized force of signed pair tensions u: the pulling side of each pair acts.

        A negative u pulls the antagonist at -r with |u| (for bending-only bases this equals B u);
        an unpaired tendon with u < 0 is slack.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (len(self.actuated),):
            raise ValueError(f"expected {len(self.actuated)} tensions, got shape {u.shape}")
        tau = np.zeros(self.n)
        for ui, ti in zip(u, self.actuated, strict=True):
            if ui < 0.0 and not self.tendons[ti].paired:
                continue  # a lone tendon cannot push: it goes slack
            side = -1.0 if ui < 0.0 else 1.0
            tau += abs(ui) * self._tendon_length_change(kin, ti, side)[1]
        return tau

    # ------------------------------------------------------------------ fused fast path
    def pack(self) -> PackedChain:
        """The chain's data as padded arrays for the compiled kernels (ccr_model.fast).

        Built on the first call and cached: the chain is immutable, so it cannot go stale.
        """
        if self._packed is None:
            self._put("_packed", self._build_pack())
        return self._packed

    def _build_pack(self) -> PackedChain:
        nb = len(self.bodies)
        st_max = max(len(b.steps) for b in self.bodies)
        ns_max = max(b.n_strain for b in self.bodies)
        nq_max = max(b.quadrature_points for b in self.bodies)
        phi_z = np.zeros((nb, st_max, 2, 6, ns_max))
        steps = np.zeros((nb, st_max))
        quad_w = np.zeros((nb, nq_max))
        phi_quad = np.zeros((nb, nq_max, 6, ns_max))
        for i, b in enumerate(self.bodies):
            phi_z[i, :len(b.steps), :, :, :b.n_strain] = b.phi_zanna
            steps[i, :len(b.steps)] = b.steps
            quad_w[i, :b.quadrature_points] = b.quad_w
            phi_quad[i, :b.quadrature_points, :, :b.n_strain] = b.phi_quad
        nodes = [len(b.steps) for b in self.bodies]

        def node(end: BodyEnd) -> int:
            return 0 if end.end == "base" else nodes[end.body]

        as_int = np.int64
        return PackedChain(
            np.array([1 if b.free_base else 0 for b in self.bodies], dtype=as_int),
            np.array([b.base_pose for b in self.bodies]),
            phi_z, steps, np.array(nodes, dtype=as_int),
            np.array([b.n_strain for b in self.bodies], dtype=as_int),
            np.array([b.n_base for b in self.bodies], dtype=as_int),
            np.array([s.start for s in self.slices], dtype=as_int),
            np.array([b.ndof for b in self.bodies], dtype=as_int),
            quad_w, np.array([b.quadrature_points for b in self.bodies], dtype=as_int), phi_quad,
            np.array([j.a.body for j in self.joints], dtype=as_int),
            np.array([node(j.a) for j in self.joints], dtype=as_int),
            np.array([-1 if j.b is None else j.b.body for j in self.joints], dtype=as_int),
            np.array([0 if j.b is None else node(j.b) for j in self.joints], dtype=as_int),
            np.array([j.Ad_offset_inv for j in self.joints]).reshape(-1, 6, 6),
            np.array([j.offset for j in self.joints]).reshape(-1, 4, 4),
            np.array([j.world_pose for j in self.joints]).reshape(-1, 4, 4),
            np.array([self.tendons[i].body for i in self.actuated], dtype=as_int),
            np.array([self.tendons[i].r for i in self.actuated]).reshape(-1, 3),
            np.array([1 if self.tendons[i].paired else 0 for i in self.actuated], dtype=as_int),
            self.K.copy(), self.D.copy(), self.gravity.copy(),
        )

    # ------------------------------------------------------------------ convenience
    def state_slices(self) -> dict[str, slice]:
        return {b.name: sl for b, sl in zip(self.bodies, self.slices, strict=True)}


def seat_free_bases(chain: ClosedChain) -> ClosedChain:
    """The chain with every free base without an initial pose given the pose of the frame it is
    joined to (a new chain: ClosedChain is immutable).

    The partner is evaluated in the reference (q = 0) configuration, so the assembled chain starts
    with that loop closed; other loops are closed by the statics' assembly continuation.
    """
    q0 = np.zeros(chain.n)
    for _ in range(len(chain.bodies)):
        pending = [i for i, b in enumerate(chain.bodies) if not b.seated]
        if not pending:
            return chain
        kin = chain.kinematics(q0)
        for joint in chain.joints:
            sides = [(joint.a, joint.b), (joint.b, joint.a)]
            for mine, other in sides:
                if mine is None or mine.end != "base" or chain.bodies[mine.body].seated:
                    continue
                if other is not None and not chain.bodies[other.body].seated:
                    continue
                g_other = (joint.world_pose if other is None
                           else chain.end_state(kin, other).g)
                # g_b = g_a g_off: solve for the unseated side
                if mine is joint.b:
                    g_mine = g_other @ joint.offset
                else:
                    g_mine = g_other @ se3.inv(joint.offset)
                bodies = list(chain.bodies)
                bodies[mine.body] = dataclasses.replace(bodies[mine.body], base_pose=g_mine,
                                                        seated=True)
                chain = chain.replace(bodies=bodies)
                kin = chain.kinematics(q0)
    for i, b in enumerate(chain.bodies):
        if not b.seated:
            raise UnseatedBaseError(i, f"free body '{b.name}' has no initial_pose and its base "
                                    "is not joined to a fixed body or the world")
    return chain
