"""Constrained forward dynamics of the closed chain and its time integrators.

M qdd + C qd + K q + D qd = tau + F_g + A^T lambda (eq. 19) with the
loop constraints kept by Baumgarte stabilisation, A qdd + Adot qd + 2/T A qd + e/T^2 = 0, and
lambda from the Schur complement of the KKT system [M A^T; A 0].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .chain import ClosedChain
from .fast import integrators, linalg
from .fast.plant import plant_accelerations
from .rig import BAUMGARTE_TIME

INTEGRATORS = tuple(integrators.INTEGRATOR_CODES)
#: the integrators that take one acceleration per step, with their codes in step_state
SINGLE_STAGE = {name: integrators.INTEGRATOR_CODES[name] for name in ("euler", "semi_implicit")}


@dataclass
class Accelerations:
    qdd: np.ndarray
    multipliers: np.ndarray
    constraint_error: np.ndarray


class Plant:
    """The simulated closed chain with its true inertial parameters theta."""

    def __init__(self, chain: ClosedChain, theta: np.ndarray | None = None,
                 inertia_scale: float = 1.0, baumgarte_time: float = BAUMGARTE_TIME,
                 integrator: str = "semi_implicit") -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator '{integrator}', expected one of {INTEGRATORS}")
        if baumgarte_time <= 0.0:
            raise ValueError("baumgarte_time must be positive")
        self.chain = chain
        base = chain.theta_nominal if theta is None else np.asarray(theta, dtype=float)
        self.theta = inertia_scale * base
        self.baumgarte_time = baumgarte_time
        self.integrator = integrator
        # the packed kernel needs joints to close loops (the Schur complement); cheap to build
        self._packed = chain.pack() if chain.backend == "fast" and chain.n_c else None

    def accelerations(self, q: np.ndarray, qd: np.ndarray, tensions: np.ndarray,
                      external: np.ndarray | None = None) -> Accelerations:
        """qdd and the multipliers at (q, qd) under tendon tensions (signed pairs, N)."""
        ch = self.chain
        if self._packed is not None and external is None:
            u = np.zeros(0) if len(tensions) == 0 else np.asarray(tensions, dtype=float)
            qdd, lam, e = plant_accelerations(self._packed, np.asarray(q, dtype=float),
                                              np.asarray(qd, dtype=float), self.theta, u,
                                              self.baumgarte_time)
            return Accelerations(qdd, lam, e)
        state = ch.kinematics(q, qd)
        M = state.mass_matrix(self.theta)
        f = state.free_force(self.theta)
        if len(tensions):
            f = f + state.tendon_force(tensions)
        if external is not None:
            f = f + external
        if ch.n_c == 0:
            return Accelerations(np.linalg.solve(M, f), np.zeros(0), np.zeros(0))
        A, Adot_qd, e = state.constraints
        qdd, lam = constrained_accelerations(M, f, A, Adot_qd, e, qd, self.baumgarte_time)
        return Accelerations(qdd, lam, e)

    def step(self, q: np.ndarray, qd: np.ndarray, tensions: np.ndarray, dt: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """One step of the chosen integrator with the tensions held over the step."""
        def f(qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
            return self.accelerations(qq, vv, tensions).qdd
        return integrate(self.integrator, f, q, qd, dt)

    def energy(self, q: np.ndarray, qd: np.ndarray) -> tuple[float, float]:
        """Kinetic and potential (elastic + gravity) energy with the true parameters."""
        state = self.chain.kinematics(q, qd)
        return state.kinetic_energy(self.theta), state.potential_energy(self.theta)


def constrained_accelerations(M: np.ndarray, f: np.ndarray, A: np.ndarray, Adot_qd: np.ndarray,
                              e: np.ndarray, qd: np.ndarray, baumgarte_time: float
                              ) -> tuple[np.ndarray, np.ndarray]:
    """qdd and lambda of M qdd = f + A^T lambda with A qdd + Adot qd + 2/T A qd + e/T^2 = 0
    (fast.linalg.kkt_accelerations, the one KKT solve)."""
    c = np.ascontiguousarray
    return linalg.kkt_accelerations(c(M, dtype=float), c(f, dtype=float), c(A, dtype=float),
                                    c(Adot_qd, dtype=float), c(e, dtype=float),
                                    c(qd, dtype=float), float(baumgarte_time))


def integrate(method: str, f: Callable[[np.ndarray, np.ndarray], np.ndarray], q: np.ndarray,
              qd: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of a second-order ODE qdd = f(q, qd).

    euler: y_{k+1} = y_k + dt f(y_k) (the paper's); semi_implicit: velocity first, then the
    position with the new velocity (symplectic Euler); rk4: classical Runge-Kutta
    (fast.integrators.rk4_slope), its first stage at (q, qd) themselves.
    """
    if method in SINGLE_STAGE:
        return integrators.step_state(SINGLE_STAGE[method], q, qd, f(q, qd), dt)
    if method != "rk4":
        raise ValueError(f"unknown integrator '{method}', expected one of {INTEGRATORS}")
    V = np.empty((4, len(q)))
    Acc = np.empty((4, len(q)))
    qs, vs = q, qd
    for stage in range(4):
        qs, vs = integrators.rk4_slope(q, qd, V, Acc, stage, vs, f(qs, vs), dt)
    return qs, vs
