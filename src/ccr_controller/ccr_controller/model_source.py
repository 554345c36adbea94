"""The `model` state source: the paper's experimental scheme (Section VI-A).

On the rig only the midpoint is measured. The controller carries its own model of the chain
(at its own parameters: nominal; the truth for the oracle) and, for each measurement period,
integrates it forward in substeps with the control law closed on the model's (q, qdot) and the
measured midpoint held in e; the tendon
displacements S(q) of the model's configuration at the end of the period are what the servos are
sent. The model is integrated with the paper's explicit Euler unless told otherwise.

With the observer (rig_observer.py; the node's observer.time_constant) the error uses the model's
midpoint plus a low-passed offset to the measurement instead of the measurement held.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ccr_model import fast
from ccr_model.chain import ClosedChain, ConstraintRankError
from ccr_model.plant import INTEGRATORS, SINGLE_STAGE

from . import fused as compiled
from . import kernel
from .allocation import Allocation
from .law import ControllerFaultError, ControlStep, ProjectedController
from .reference import Reference
from .rig_observer import MidpointObserver, RigObserver
from .terms import StepTerms, constrained_accelerations, tendon_force_is_linear


class ModelPropagator:
    """Integrates the controller's nominal model over measurement periods."""

    def __init__(self, chain: ClosedChain, controller: ProjectedController, q0: np.ndarray,
                 qd0: np.ndarray | None = None, dt: float = 3.5e-4,
                 theta: np.ndarray | None = None, baumgarte_time: float = 0.01,
                 integrator: str = "euler", max_substeps: int = 100000,
                 fused: bool = True, observer: RigObserver | None = None) -> None:
        if integrator not in SINGLE_STAGE:
            raise ValueError(f"model integrator must be 'euler' or 'semi_implicit' (of "
                             f"{INTEGRATORS}), got '{integrator}'")
        if not dt > 0.0:
            raise ValueError(f"model step must be positive, got {dt}")
        self.chain = chain
        self.controller = controller
        self.dt = float(dt)
        # the controller's own parameters: nominal, or the truth for the oracle (a model at
        # nominal driven by a law at the truth would fight its own gravity compensation)
        self.theta = (controller.theta_init.copy() if theta is None
                      else np.asarray(theta, float))
        self.baumgarte_time = baumgarte_time
        self.integrator = integrator
        self.max_substeps = max_substeps
        self.observer = MidpointObserver(observer if observer is not None else RigObserver())
        self.linear_tendons = tendon_force_is_linear(chain)
        # the compiled period of fused.py when the chain allows it (else the reference loop)
        self._fused = fused and compiled.supports(chain)
        if self._fused:
            self._pk = chain.pack()
            self._task = (chain.task_point.body, compiled.task_node(chain))
        self.reset(q0, qd0)

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(self.chain.n) if qd0 is None else np.array(qd0, dtype=float)
        self._terms: StepTerms | None = None
        self.observer.reset()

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
        offset = None
        if self.observer.config.active:
            offset = self.observer.update(x_measured, self.terms.task[0], span)
        if self._fused:
            step = self._advance_fused(float(t0), h, n_sub, x_measured, reference, offset)
        else:
            step = self._advance_reference(t0, h, n_sub, x_measured, reference, offset)
        if offset is not None:
            # what is reported (ControllerState x and error) stays the measurement; the law's
            # x_model + c is internal
            x = np.array(x_measured, dtype=float)
            step = replace(step, x=x, e=step.x_d - x)
            self.controller.last = step
        return step

    def _advance_reference(self, t0: float, h: float, n_sub: int, x_measured: np.ndarray,
                           reference: Reference, offset: np.ndarray | None) -> ControlStep:
        """advance() through ProjectedController.update, substep by substep."""
        q_start, qd_start = self.q.copy(), self.qd.copy()
        step: ControlStep | None = None
        for k in range(n_sub):
            t = t0 + k * h
            terms = self.terms
            x = x_measured if offset is None else terms.task[0] + offset
            step = self.controller.update(t, terms, reference(t), x=x)
            force = terms.tendon_force(step.u, self.linear_tendons)
            if not self.linear_tendons:
                self.controller.record_applied(force)
            qdd = constrained_accelerations(terms, self.theta, force, self.baumgarte_time)
            q_new, qd_new = fast.step_state(SINGLE_STAGE[self.integrator], self.q, self.qd, qdd,
                                            h)
            if not (np.all(np.isfinite(q_new)) and np.all(np.isfinite(qd_new))):
                self.q, self.qd, self._terms = q_start, qd_start, None
                raise ControllerFaultError(f"the controller's model diverged at t = {t:.6f} s")
            self.q, self.qd, self._terms = q_new, qd_new, None
        assert step is not None
        return step

    def _advance_fused(self, t0: float, h: float, n_sub: int, x_measured: np.ndarray,
                       reference: Reference, offset: np.ndarray | None) -> ControlStep:
        """advance() through fused.run_model_period; the controller's memory is written back."""
        ctrl = self.controller
        x_d, xd_d = reference.positions_and_velocities(t0 + h * np.arange(n_sub))
        dt_first = (t0 - ctrl.t_prev) if ctrl.t_prev is not None else 0.0
        if dt_first < 0.0:
            raise ValueError(f"update time went backwards ({t0} after {ctrl.t_prev})")
        previous = ctrl.allocator.previous.copy()
        q, qd, q_last, qd_last, out, memory, status, events, previous = compiled.run_model_period(
            self._pk, ctrl.config, ctrl.memory, self.q, self.qd, self.theta, dt_first, h, x_d,
            xd_d, *((np.asarray(x_measured, dtype=float), compiled.X_MEASURED) if offset is None
                    else (offset, compiled.X_OBSERVED)), *self._task, self.baumgarte_time,
            compiled.INTEGRATOR_CODES[self.integrator], previous)
        if status == kernel.RANK_LOST:
            raise ConstraintRankError(f"constraint Jacobian A of the controller's model lost row "
                                      f"rank in the period from t = {t0:.6f} s")
        x, e, xd_r, s, tau_p, u_raw, u, saturated, tau, S_abs = out[6:]
        S = S_abs - ctrl.S_ref
        outputs = (memory.theta_hat, memory.theta_rate, memory.qd_r, memory.qdd_r, e, u_raw,
                   tau_p, S)
        if status != kernel.OK or not (all(np.isfinite(a).all() for a in outputs)
                                       and np.isfinite(q).all() and np.isfinite(qd).all()):
            raise ControllerFaultError(f"the controller's model diverged in the period from "
                                       f"t = {t0:.6f} s")
        t_last = t0 + (n_sub - 1) * h
        V = float("nan")
        if ctrl.theta_true is not None:
            M = self.chain.mass_matrix(self.chain.kinematics(q_last, qd_last), ctrl.theta_true)
            V = ctrl.lyapunov(M, s, memory.theta_hat)
        ctrl.memory = memory
        ctrl.t_prev = t_last
        ctrl.allocator.previous = previous
        ctrl.allocator.events_per_tendon += events
        self.q, self.qd, self._terms = q, qd, None
        step = ControlStep(t=t_last, x=x, x_d=x_d[-1].copy(), e=e, xd_r=xd_r, qd_r=memory.qd_r,
                           qdd_r=memory.qdd_r, s=s, tau_p=tau_p, tau=tau,
                           allocation=Allocation(u_raw, u, saturated),
                           theta_hat=memory.theta_hat.copy(), theta_rate=memory.theta_rate,
                           S=S, V=V, saturation_events=ctrl.saturation_events)
        ctrl.last = step
        return step
