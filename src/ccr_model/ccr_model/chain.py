"""The closed chain as data: bodies with fixed or free bases, loop-closing joints, tendons, a task
point, gravity and the backend that evaluates the per-body terms.

Bodies are open chains of their own (a base is a fixed pose or a free 6-DOF base), so M, K and D
are block diagonal and every body's Jacobian has non-zero columns only in its own coordinates;
the loops are closed by the Pfaffian constraints A(q) qdot = 0 (eq. 15). All terms that carry
the screw inertia are linear in theta = [rho Jx, rho Jy, rho Jz, rho A] per body (eq. 28).

A ClosedChain holds no state and computes nothing: the data of one state (q, qdot) are a
ChainState (state.py), and the algorithms are free functions of (chain, state) in the modules
named after them (task, dynamics, constraints, tendons). docs/model.md shows the layout.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from . import backend_fast, backend_reference, se3
from .backend_reference import PARAMETER_ROWS
from .body import Body, frozen_array
from .fast.packed import PackedChain

BACKENDS = ("fast", "reference")

PARAMETER_NAMES: tuple[str, ...] = ("rho_Jx", "rho_Jy", "rho_Jz", "rho_A")

__all__ = ["BACKENDS", "PARAMETER_NAMES", "PARAMETER_ROWS", "BodyEnd", "ClosedChain",
           "FixedJoint", "FrozenChainError", "TaskPoint", "Tendon"]


def backend_module(name: str) -> ModuleType:
    """The backend module of a name in BACKENDS."""
    if name == "reference":
        return backend_reference
    if name == "fast":
        return backend_fast
    raise ValueError(f"backend '{name}' unavailable (choose from {BACKENDS})")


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
    with_backend(name), with_task_point(body, X). The data of a state (q, qdot) live in a
    ChainState(chain, q, qd). The backend ('fast' or 'reference') is chosen once: the chain
    holds its module (backend_fast or backend_reference), through which the algorithms evaluate
    every per-body term.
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

    def body_index(self, name: str) -> int:
        for i, b in enumerate(self.bodies):
            if b.name == name:
                return i
        raise KeyError(f"no body named '{name}' (bodies: {[b.name for b in self.bodies]})")

    def state_slices(self) -> dict[str, slice]:
        return {b.name: sl for b, sl in zip(self.bodies, self.slices, strict=True)}

    # ------------------------------------------------------------------ the packed copy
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
