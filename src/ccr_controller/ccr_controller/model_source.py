"""The `model` state source: the paper's experimental scheme (Section VI-A).

On the rig only the midpoint is measured. The controller carries its own model of the chain
(nominal theta) and, for each measurement period, integrates it forward in substeps with the
control law closed on the model's (q, qdot) and the measured midpoint held in e; the tendon
displacements S(q) of the model's configuration at the end of the period are what the servos are
sent. The model is integrated with the paper's explicit Euler unless told otherwise.
"""

from __future__ import annotations

import numpy as np

from ccr_model.chain import ClosedChain
from ccr_model.plant import INTEGRATORS

from .law import ControllerFaultError, ControlStep, ProjectedController
from .reference import Reference
from .terms import StepTerms, constrained_accelerations, tendon_force_is_linear


class ModelPropagator:
    """Integrates the controller's nominal model over measurement periods."""

    def __init__(self, chain: ClosedChain, controller: ProjectedController, q0: np.ndarray,
                 qd0: np.ndarray | None = None, dt: float = 3.5e-4,
                 theta: np.ndarray | None = None, baumgarte_time: float = 0.01,
                 integrator: str = "euler", max_substeps: int = 100000) -> None:
        if integrator not in ("euler", "semi_implicit"):
            raise ValueError(f"model integrator must be 'euler' or 'semi_implicit' (of "
                             f"{INTEGRATORS}), got '{integrator}'")
        if not dt > 0.0:
            raise ValueError(f"model step must be positive, got {dt}")
        self.chain = chain
        self.controller = controller
        self.dt = float(dt)
        self.theta = chain.theta_nominal.copy() if theta is None else np.asarray(theta, float)
        self.baumgarte_time = baumgarte_time
        self.integrator = integrator
        self.max_substeps = max_substeps
        self.linear_tendons = tendon_force_is_linear(chain)
        self.reset(q0, qd0)

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(self.chain.n) if qd0 is None else np.array(qd0, dtype=float)
        self._terms: StepTerms | None = None

    @property
    def terms(self) -> StepTerms:
        """Model terms at the current model state (cached until the state moves)."""
        if self._terms is None:
            self._terms = StepTerms.at(self.chain, self.q, self.qd)
        return self._terms

    @property
    def displacement(self) -> np.ndarray:
        """S(q_model) relative to the controller's displacement reference [m]."""
        return self.terms.tendons[0] - self.controller.S_ref

    def advance(self, t0: float, t1: float, x_measured: np.ndarray, reference: Reference
                ) -> ControlStep:
        """Integrate the model from t0 to t1 (substeps of at most dt) with x_measured held.

        Returns the last control update; the model state then sits at t1. On a non-finite model
        state the model is left where it was at t0 and ControllerFaultError is raised.
        """
        span = float(t1) - float(t0)
        if span <= 0.0:
            raise ValueError(f"measurement period must be positive, got {span}")
        n_sub = max(1, int(np.ceil(span / self.dt - 1e-9)))
        if n_sub > self.max_substeps:
            raise ValueError(f"period {span} s needs {n_sub} substeps (> {self.max_substeps})")
        h = span / n_sub
        q_start, qd_start = self.q.copy(), self.qd.copy()
        step: ControlStep | None = None
        for k in range(n_sub):
            t = t0 + k * h
            terms = self.terms
            step = self.controller.update(t, terms, reference(t), x=x_measured)
            force = terms.tendon_force(step.u, self.linear_tendons)
            qdd = constrained_accelerations(terms, self.theta, force, self.baumgarte_time)
            if self.integrator == "euler":
                q_new, qd_new = self.q + h * self.qd, self.qd + h * qdd
            else:
                qd_new = self.qd + h * qdd
                q_new = self.q + h * qd_new
            if not (np.all(np.isfinite(q_new)) and np.all(np.isfinite(qd_new))):
                self.reset(q_start, qd_start)
                raise ControllerFaultError(f"the controller's model diverged at t = {t:.6f} s")
            self.q, self.qd, self._terms = q_new, qd_new, None
        assert step is not None
        return step
