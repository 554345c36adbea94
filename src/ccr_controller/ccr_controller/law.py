"""The projected adaptive controller of Section IV, its comparison variants and the oracle.

Per update at time t, from the model terms at (q, qdot) and a midpoint x (the formulas are
kernel.py's, shared with the compiled loops of fused.py):

- e = x_d - x (eq. 35), xdot_r = xdot_d + Lambda e (eq. 36),
- qdot_r = P J^+ xdot_r (eq. 37, the projected differential inverse kinematics),
- qddot_r: backward difference of qdot_r between consecutive updates, (qdot_r,k - qdot_r,k-1)/dt
  (zero at the first update). It is the derivative of the qdot_r sequence the controller
  actually produces, so s_k - s_k-1 = (qdot_k - qdot_k-1) - dt qddot_r,k exactly,
- s = qdot - qdot_r,
- tau_p = P K q + P D qdot - P F_ext + P Y(q, qdot, qdot_r, qddot_r) theta_hat - K_s s
  (eq. 43),
- tensions: least squares of P B u = tau_p, clipped (kernel.allocate; the saturation events
  counted in allocation.py),
- theta_hat: explicit Euler of theta_hat_dot between updates: eq. 46 (-Gamma Y^T P s, the
  ``paper`` law) or the scaled, projected composite law (adaptation.py).

Modes, with identical gains: ``adaptive`` (as above), ``nominal`` (theta_hat frozen at its initial,
nominal value: no adaptation), ``baseline`` (no P Y theta_hat term and no adaptation), ``oracle``
(the nominal law with the true parameters: the bound of what adaptation can reach; needs
theta_true). V = 1/2 s^T M s + 1/2 theta_tilde^T Gamma^-1 theta_tilde (eq. 47, Gamma in theta
units) is evaluated when the true theta is known (simulation), with M at the true theta.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ccr_model.chain import ClosedChain
from ccr_model.constraints import PROJECTOR_RCOND, ConstraintRankError, projector
from ccr_model.dynamics import mass_matrix, regressor
from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_model.tendons import tendons

from . import kernel
from .adaptation import COMPOSITE, Adaptation
from .allocation import Allocation, TensionAllocator
from .gains import Gains
from .reference import ReferenceSample

MODES = ("adaptive", "nominal", "baseline", "oracle")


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


def law_config(chain: ClosedChain, gains: Gains, mode: str, adaptation: Adaptation,
               bound: float, rcond: float, F_ext: np.ndarray,
               projector_rcond: float = PROJECTOR_RCOND,
               task_inverse: str = "projected") -> kernel.LawConfig:
    """The kernel's constants of one controller."""
    adaptation.check()
    lo, hi = adaptation.bounds(chain.theta_nominal)
    return kernel.LawConfig(
        Lambda=gains.Lambda, Ks=gains.Ks,
        Gamma=adaptation.gamma_matrix(gains.Gamma, chain.theta_nominal),
        # writable copies of the chain's read-only K, D: the kernels keep plain-array types
        K=np.array(chain.K, dtype=float), D=np.array(chain.D, dtype=float),
        F_ext=np.asarray(F_ext, dtype=float), use_model=mode != "baseline",
        adapt=mode == "adaptive", theta_scale=adaptation.scale(chain.theta_nominal),
        theta_lo=lo, theta_hi=hi, kappa=adaptation.kappa_used,
        filter_time=adaptation.filter_used, bound=float(bound), rcond=float(rcond),
        projector_rcond=float(projector_rcond), task_inverse=kernel.TASK_INVERSES[task_inverse])


class ProjectedController:
    """Projected adaptive / nominal / baseline / oracle midpoint controller (eqs. 43, 46)."""

    def __init__(self, chain: ClosedChain, gains: Gains, mode: str = "adaptive",
                 tension_bound: float = 20.0, theta_init: np.ndarray | None = None,
                 theta_true: np.ndarray | None = None, external_force: np.ndarray | None = None,
                 displacement_reference: np.ndarray | None = None,
                 adaptation: Adaptation = COMPOSITE, task_inverse: str = "projected") -> None:
        if mode not in MODES:
            raise ValueError(f"unknown controller mode '{mode}', expected one of {MODES}")
        if task_inverse not in kernel.TASK_INVERSES:
            raise ValueError(f"unknown task inverse '{task_inverse}', expected one of "
                             f"{tuple(kernel.TASK_INVERSES)}")
        gains.check(chain.n, chain.n_theta)
        self.chain = chain
        self.gains = gains
        self.mode = mode
        self.adaptation = adaptation
        self.allocator = TensionAllocator(len(chain.actuated), tension_bound)
        self.theta_true = None if theta_true is None else np.array(theta_true, dtype=float)
        if mode == "oracle":
            if self.theta_true is None:
                raise ValueError("the oracle controller needs the true parameters (theta_true)")
            theta_init = self.theta_true
        self.theta_init = (chain.theta_nominal.copy() if theta_init is None
                           else np.array(theta_init, dtype=float))
        for name, th in (("theta_init", self.theta_init), ("theta_true", self.theta_true)):
            if th is not None and th.shape != (chain.n_theta,):
                raise ValueError(f"{name} must have shape ({chain.n_theta},), got {th.shape}")
        self.F_ext = np.zeros(chain.n) if external_force is None else np.asarray(
            external_force, dtype=float)
        self.S_ref = (np.zeros(len(chain.actuated)) if displacement_reference is None
                      else np.asarray(displacement_reference, dtype=float))
        self.config = law_config(chain, gains, mode, adaptation, tension_bound,
                                 self.allocator.rcond, self.F_ext, task_inverse=task_inverse)
        self._Gamma_inv = np.linalg.inv(self.config.Gamma)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, theta_hat: np.ndarray | None = None) -> None:
        """Forget the update history; theta_hat back to theta_init (or the given value)."""
        th = self.theta_init if theta_hat is None else np.asarray(theta_hat, dtype=float)
        self.memory = kernel.initial_memory(th, self.chain.n)
        self.t_prev: float | None = None
        self._kin_prev: ChainState | None = None
        self.allocator.reset()
        self.last: ControlStep | None = None

    def set_history(self, t_prev: float, qd_r_prev: np.ndarray) -> None:
        """Pretend an update at t_prev produced qd_r_prev (the next qddot_r differences it)."""
        self.t_prev = float(t_prev)
        self.memory = self.memory._replace(qd_r=np.array(qd_r_prev, dtype=float), has_prev=True,
                                           qd_prev=np.zeros(self.chain.n))

    def record_applied(self, force: np.ndarray) -> None:
        """The generalized force actually applied after the last update, when it is not B u
        (a tendon model that is not linear in u, or tau_p applied directly)."""
        self.memory = self.memory._replace(tau_prev=np.asarray(force, dtype=float).copy())

    @property
    def theta_hat(self) -> np.ndarray:
        return self.memory.theta_hat

    @property
    def adapts(self) -> bool:
        return self.mode == "adaptive"

    @property
    def uses_model(self) -> bool:
        return self.mode != "baseline"

    @property
    def saturation_events(self) -> int:
        return self.allocator.events

    def lyapunov(self, M_true: np.ndarray, s: np.ndarray, theta_hat: np.ndarray) -> float:
        """V = 1/2 s^T M s + 1/2 theta_tilde^T Gamma^-1 theta_tilde (eq. 47)."""
        assert self.theta_true is not None
        tt = theta_hat - self.theta_true
        return float(0.5 * s @ M_true @ s + 0.5 * tt @ self._Gamma_inv @ tt)

    # ------------------------------------------------------------------ the law
    def elapsed(self, t: float) -> float:
        """Time from the previous update to t (0 at the first); ValueError if t is earlier."""
        if self.t_prev is None:
            return 0.0
        dt = float(t) - self.t_prev
        if dt < 0.0:
            raise ValueError(f"update time went backwards ({t} after {self.t_prev})")
        return dt

    def update(self, t: float, state: ChainState, ref: ReferenceSample,
               x: np.ndarray | None = None) -> ControlStep:
        """One control update at time t at the state of the chain; x defaults to the model's
        midpoint there.

        The controller's state (theta_hat, the qdot_r history, saturation counters) changes only
        if every output is finite; otherwise ControllerFaultError is raised.
        """
        t = float(t)
        dt = self.elapsed(t)
        chain, cfg, mem = self.chain, self.config, self.memory
        q, qd = state.q, state.qd
        point = task(chain, state)
        x_meas = point.x if x is None else np.asarray(x, dtype=float)
        P = projector(chain, state)
        Jt = np.ascontiguousarray(point.J)
        x_d = np.asarray(ref.x, dtype=float)
        theta_hat, e, xd_r, qd_r, qdd_r, s, qdd_meas, has_pred = kernel.law_begin(
            cfg, mem, dt, q, qd, x_meas, x_d, np.asarray(ref.xd, dtype=float), Jt, P)
        p = chain.n_theta
        Y = (regressor(chain, state, qd_r, qdd_r) if cfg.use_model
             else np.zeros((chain.n, p)))
        Y_pred = np.zeros((chain.n, p))
        if has_pred and self._kin_prev is not None:
            # the previous state's kinematics carry qdot_prev, so this is Y(., qdot, qddot)
            Y_pred = regressor(chain, self._kin_prev, mem.qd_prev, qdd_meas)
        else:
            has_pred = False
        tendon_terms = tendons(chain, state)
        memory, tau_p, u_raw, u, saturated, tau, status = kernel.law_end(
            cfg, mem, dt, theta_hat, q, qd, s, qd_r, qdd_r, P, np.ascontiguousarray(Y),
            np.ascontiguousarray(Y_pred), has_pred, np.ascontiguousarray(tendon_terms.dS))
        step = self.finish_update(t, status, memory, x=x_meas, x_d=x_d, e=e, xd_r=xd_r, s=s,
                                  tau_p=tau_p, u_raw=u_raw, u=u, saturated=saturated, tau=tau,
                                  S=tendon_terms.S - self.S_ref,
                                  mass_true=lambda: mass_matrix(chain, state, self.theta_true))
        self._kin_prev = state
        return step

    def finish_update(self, t: float, status: int, memory: kernel.LawMemory, *, x: np.ndarray,
                      x_d: np.ndarray, e: np.ndarray, xd_r: np.ndarray, s: np.ndarray,
                      tau_p: np.ndarray, u_raw: np.ndarray, u: np.ndarray,
                      saturated: np.ndarray, tau: np.ndarray, S: np.ndarray,
                      mass_true: Callable[[], np.ndarray],
                      counted: tuple[np.ndarray, np.ndarray] | None = None) -> ControlStep:
        """The end of every update path (this class's, the compiled plant update's, the model
        source's periods): check the outputs, write the law's memory back, count saturation
        events and build the ControlStep. u and saturated are kernel.law_end's (the tensions
        clipped there, once); u_raw the least-squares tensions before clipping.

        ``status``: kernel.py's (RANK_LOST raises ConstraintRankError); a non-finite output raises
        ControllerFaultError naming it, with the controller's state left unchanged.
        ``mass_true()``: M at the true theta, for V (called only when the truth is known).
        ``counted``: (events per tendon, saturated flags of the last update) when the caller's
        compiled loop already counted the saturation transitions of several updates.
        """
        if status == kernel.RANK_LOST:
            raise ConstraintRankError(f"constraint Jacobian A lost row rank at t = {t:.6f} s")
        theta_hat = memory.theta_hat  # law_begin's estimate, which law_end keeps
        checks = {"x": x, "e": e, "qdot_r": memory.qd_r, "qddot_r": memory.qdd_r, "s": s,
                  "tau_p": tau_p, "u": u_raw, "theta_hat": theta_hat,
                  "theta_hat_dot": memory.theta_rate, "S": S}
        bad = [name for name, a in checks.items() if not np.all(np.isfinite(a))]
        if status != kernel.OK or bad:
            raise ControllerFaultError(f"non-finite {', '.join(bad) or 'output'} at "
                                       f"t = {t:.6f} s")
        V = float("nan")
        if self.theta_true is not None:
            V = self.lyapunov(mass_true(), s, theta_hat)
        alloc = self.allocator.record(u_raw, u, saturated, counted)
        self.memory = memory
        self.t_prev = float(t)
        self._kin_prev = None  # a path that keeps kinematics for the next update sets them
        step = ControlStep(t=float(t), x=x, x_d=x_d, e=e, xd_r=xd_r, qd_r=memory.qd_r,
                           qdd_r=memory.qdd_r, s=s, tau_p=tau_p, tau=tau, allocation=alloc,
                           theta_hat=theta_hat.copy(), theta_rate=memory.theta_rate, S=S, V=V,
                           saturation_events=self.allocator.events)
        self.last = step
        return step
