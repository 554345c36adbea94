"""The projected adaptive controller of Section IV and its two comparison variants.

Per update at time t, from the model terms at (q, qdot) and a midpoint x:

- e = x_d - x (eq. e_def), xdot_r = xdot_d + Lambda e (eq. xr_def),
- qdot_r = P J^+ xdot_r (the paper's projected differential inverse kinematics),
- qddot_r: backward difference of qdot_r between consecutive updates, (qdot_r,k - qdot_r,k-1)/dt
  (zero at the first update). It is the derivative of the qdot_r sequence the controller
  actually produces, so s_k - s_k-1 = (qdot_k - qdot_k-1) - dt qddot_r,k exactly,
- s = qdot - qdot_r (eq. s_def),
- tau_p = P K q + P D qdot - P F_ext + P Y(q, qdot, qdot_r, qddot_r) theta_hat - K_s s
  (eq. u_adapt),
- tensions: least squares of P B u = tau_p, clipped (allocation.py),
- theta_hat: explicit Euler of theta_hat_dot = -Gamma Y^T P s (eq. theta_dot) between updates.

Modes, with identical gains: ``adaptive`` (as above), ``nominal`` (theta_hat frozen at its initial,
nominal value: no adaptation), ``baseline`` (no P Y theta_hat term and no adaptation).
V = 1/2 s^T M s + 1/2 theta_tilde^T Gamma^-1 theta_tilde (eq. Lyapunov function) is evaluated
when the true theta is known (simulation), with M at the true theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccr_model.chain import ClosedChain

from .allocation import Allocation, TensionAllocator
from .gains import Gains
from .reference import ReferenceSample
from .terms import StepTerms

MODES = ("adaptive", "nominal", "baseline")


class ControllerFaultError(RuntimeError):
    """The update produced a non-finite value; the controller's state was left unchanged."""


@dataclass(frozen=True)
class ControlStep:
    """Everything one update computed (SI units)."""

    t: float
    x: np.ndarray  # midpoint used in e [m]
    x_d: np.ndarray  # desired midpoint [m]
    e: np.ndarray  # x_d - x [m]
    xd_r: np.ndarray  # task reference velocity [m/s]
    qd_r: np.ndarray
    qdd_r: np.ndarray
    s: np.ndarray
    tau_p: np.ndarray  # the law's projected generalized force
    tau: np.ndarray  # generalized force of the clipped tensions, B u
    allocation: Allocation
    theta_hat: np.ndarray  # estimate used in this update
    theta_rate: np.ndarray  # theta_hat_dot of this update (zero unless adaptive)
    S: np.ndarray  # tendon displacements relative to the displacement reference [m]
    V: float  # Lyapunov function [J], NaN without the true theta
    saturation_events: int

    @property
    def u(self) -> np.ndarray:
        return self.allocation.u

    @property
    def saturated(self) -> np.ndarray:
        return self.allocation.saturated

    @property
    def error_norm(self) -> float:
        return float(np.linalg.norm(self.e))


class ProjectedController:
    """Projected adaptive / nominal / baseline midpoint controller (eqs. u_adapt, theta_dot)."""

    def __init__(self, chain: ClosedChain, gains: Gains, mode: str = "adaptive",
                 tension_bound: float = 20.0, theta_init: np.ndarray | None = None,
                 theta_true: np.ndarray | None = None, external_force: np.ndarray | None = None,
                 displacement_reference: np.ndarray | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown controller mode '{mode}', expected one of {MODES}")
        gains.check(chain.n, chain.n_theta)
        self.chain = chain
        self.gains = gains
        self.mode = mode
        self.allocator = TensionAllocator(len(chain.actuated), tension_bound)
        self.theta_init = (chain.theta_nominal.copy() if theta_init is None
                           else np.array(theta_init, dtype=float))
        self.theta_true = None if theta_true is None else np.array(theta_true, dtype=float)
        for name, th in (("theta_init", self.theta_init), ("theta_true", self.theta_true)):
            if th is not None and th.shape != (chain.n_theta,):
                raise ValueError(f"{name} must have shape ({chain.n_theta},), got {th.shape}")
        self.F_ext = np.zeros(chain.n) if external_force is None else np.asarray(
            external_force, dtype=float)
        self.S_ref = (np.zeros(len(chain.actuated)) if displacement_reference is None
                      else np.asarray(displacement_reference, dtype=float))
        self._Gamma_inv = np.linalg.inv(gains.Gamma)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, theta_hat: np.ndarray | None = None) -> None:
        """Forget the update history; theta_hat back to theta_init (or the given value)."""
        self.theta_hat = self.theta_init.copy() if theta_hat is None else np.array(theta_hat, float)
        self._t_prev: float | None = None
        self._qd_r_prev: np.ndarray | None = None
        self._qdd_r_prev = np.zeros(self.chain.n)
        self._theta_rate = np.zeros(self.chain.n_theta)
        self.allocator.reset()
        self.last: ControlStep | None = None

    def set_history(self, t_prev: float, qd_r_prev: np.ndarray) -> None:
        """Pretend an update at t_prev produced qd_r_prev (the next qddot_r differences it)."""
        self._t_prev = float(t_prev)
        self._qd_r_prev = np.array(qd_r_prev, dtype=float)

    @property
    def adapts(self) -> bool:
        return self.mode == "adaptive"

    @property
    def uses_model(self) -> bool:
        return self.mode != "baseline"

    @property
    def saturation_events(self) -> int:
        return self.allocator.events

    # ------------------------------------------------------------------ the law
    def reference_velocity(self, terms: StepTerms, xd_r: np.ndarray) -> np.ndarray:
        """qdot_r = P J^+ xdot_r, J^+ = J^T (J J^T)^-1 for the 3 x n task Jacobian."""
        J = terms.task[1]
        try:
            w = np.linalg.solve(J @ J.T, xd_r)
            Jp_x = J.T @ w
        except np.linalg.LinAlgError:
            Jp_x = np.linalg.lstsq(J, xd_r, rcond=None)[0]
        return terms.P @ Jp_x

    def update(self, t: float, terms: StepTerms, ref: ReferenceSample,
               x: np.ndarray | None = None) -> ControlStep:
        """One control update at time t; x defaults to the model's midpoint at terms.q.

        The controller's state (theta_hat, the qdot_r history, saturation counters) changes only
        if every output is finite; otherwise ControllerFaultError is raised.
        """
        t = float(t)
        chain, g = self.chain, self.gains
        q, qd = terms.q, terms.qd
        if self._t_prev is None:
            dt = 0.0
        else:
            dt = t - self._t_prev
            if dt < 0.0:
                raise ValueError(f"update time went backwards ({t} after {self._t_prev})")
        theta_hat = self.theta_hat + dt * self._theta_rate
        x_meas = terms.task[0] if x is None else np.asarray(x, dtype=float)
        e = ref.x - x_meas
        xd_r = ref.xd + g.Lambda @ e
        qd_r = self.reference_velocity(terms, xd_r)
        if self._qd_r_prev is None:
            qdd_r = np.zeros(chain.n)
        elif dt > 0.0:
            qdd_r = (qd_r - self._qd_r_prev) / dt
        else:
            qdd_r = self._qdd_r_prev
        s = qd - qd_r
        P = terms.P
        tau_p = P @ (chain.K @ q + chain.D @ qd - self.F_ext) - g.Ks @ s
        theta_rate = np.zeros(chain.n_theta)
        if self.uses_model:
            Y = chain.regressor(terms.kin, qd_r, qdd_r)
            tau_p = tau_p + P @ (Y @ theta_hat)
            if self.adapts:
                theta_rate = -g.Gamma @ (Y.T @ (P @ s))
        B = terms.B
        u_raw = self.allocator.solve(P @ B, tau_p)
        V = float("nan")
        if self.theta_true is not None:
            M = terms.mass_matrix(self.theta_true)
            tt = theta_hat - self.theta_true
            V = float(0.5 * s @ M @ s + 0.5 * tt @ self._Gamma_inv @ tt)
        S = terms.tendons[0] - self.S_ref
        checks = (x_meas, e, qd_r, qdd_r, s, tau_p, u_raw, theta_hat, theta_rate, S)
        if not np.isfinite(np.concatenate(checks)).all():
            bad = [n for n, a in zip(("x", "e", "qdot_r", "qddot_r", "s", "tau_p", "u",
                                      "theta_hat", "theta_hat_dot", "S"), checks, strict=True)
                   if not np.all(np.isfinite(a))]
            raise ControllerFaultError(f"non-finite {', '.join(bad)} at t = {t:.6f} s")
        alloc = self.allocator.clip(u_raw)
        self.theta_hat = theta_hat
        self._theta_rate = theta_rate
        self._t_prev = t
        self._qd_r_prev = qd_r
        self._qdd_r_prev = qdd_r
        step = ControlStep(t=t, x=x_meas, x_d=ref.x, e=e, xd_r=xd_r, qd_r=qd_r, qdd_r=qdd_r, s=s,
                           tau_p=tau_p, tau=B @ alloc.u, allocation=alloc,
                           theta_hat=theta_hat.copy(), theta_rate=theta_rate, S=S, V=V,
                           saturation_events=self.allocator.events)
        self.last = step
        return step
