"""The simulated closed chain under tendon tensions, and its time integrators.

Its accelerations are dynamics.accelerations' (the KKT system with Baumgarte stabilisation), or,
on a packed chain, fast.plant.plant_accelerations' (the same in one compiled call); the
integrators' formulas are fast.integrators'.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import dynamics
from .chain import ClosedChain
from .dynamics import Accelerations
from .fast import integrators
from .fast.plant import plant_accelerations
from .rig import BAUMGARTE_TIME
from .state import ChainState
from .tendons import tendon_force

INTEGRATORS = tuple(integrators.INTEGRATOR_CODES)
#: the integrators that take one acceleration per step, with their codes in step_state
SINGLE_STAGE = {name: integrators.INTEGRATOR_CODES[name] for name in ("euler", "semi_implicit")}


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
        state = ChainState(ch, q, qd)
        force = np.zeros(ch.n) if external is None else np.asarray(external, dtype=float)
        if len(tensions):
            force = force + tendon_force(ch, state, tensions)
        return dynamics.accelerations(ch, state, self.theta, force, self.baumgarte_time)

    def step(self, q: np.ndarray, qd: np.ndarray, tensions: np.ndarray, dt: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """One step of the chosen integrator with the tensions held over the step."""
        def f(qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
            return self.accelerations(qq, vv, tensions).qdd
        return integrate(self.integrator, f, q, qd, dt)

    def energy(self, q: np.ndarray, qd: np.ndarray) -> tuple[float, float]:
        """Kinetic and potential (elastic + gravity) energy with the true parameters."""
        state = ChainState(self.chain, q, qd)
        return (dynamics.kinetic_energy(self.chain, state, self.theta),
                dynamics.potential_energy(self.chain, state, self.theta))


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
