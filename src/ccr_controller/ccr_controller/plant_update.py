"""The `plant` state source's control update as one compiled call (the node's per-state path).

ProjectedController.update evaluates the chain's terms through ccr_model's Python ChainState:
about a dozen compiled kernels dispatched from Python per update, which on a 2-core machine
costs more than the arithmetic. fused.closed_loop_step does the same update (kernel.py's
law_begin / law_end on the same kinematics, the prediction regressor on the previous update's
kinematics) in one call, as the offline loop ccr-simulate runs it; it then also steps a plant
over h, which is spent here only to get the mass matrix at (q, theta) for V (a step of h = 0
with the true theta, or with theta_hat when the truth is unknown and V is NaN anyway).

The controller's state (memory, t_prev, the allocator's saturation counts, ``last``) is written
back as ProjectedController.update writes it; the previous kinematics are kept here, so one
controller runs on one of the two paths from a reset on. A test keeps their outputs equal.
"""

from __future__ import annotations

import numpy as np

from ccr_model.chain import ClosedChain, ConstraintRankError

from . import fused, kernel
from .law import ControllerFaultError, ControlStep, ProjectedController
from .reference import ReferenceSample


def supported(chain: ClosedChain) -> bool:
    """Whether the compiled update models this chain exactly (fused.supports)."""
    return fused.supports(chain)


class CompiledPlantUpdate:
    """ProjectedController.update for a measured (q, qdot) and midpoint, compiled."""

    def __init__(self, chain: ClosedChain, controller: ProjectedController) -> None:
        if not supported(chain):
            raise ValueError("the compiled update needs the fast backend, bending-only tendon "
                             "bodies and the task point on a kinematic node")
        self.chain = chain
        self.controller = controller
        self._pk = chain.pack()
        self._task = (chain.task_point.body, fused.task_node(chain))
        self._euler = fused.INTEGRATOR_CODES["euler"]
        self.reset()

    def reset(self) -> None:
        """Forget the previous update's kinematics (with ProjectedController.reset)."""
        self._kin_prev = None

    def update(self, t: float, q: np.ndarray, qd: np.ndarray, ref: ReferenceSample,
               x: np.ndarray) -> ControlStep:
        """One update at time t from the state (q, qd) and the measured midpoint x."""
        ctrl = self.controller
        t = float(t)
        dt = 0.0 if ctrl.t_prev is None else t - ctrl.t_prev
        if dt < 0.0:
            raise ValueError(f"update time went backwards ({t} after {ctrl.t_prev})")
        mem = ctrl.memory
        # the prediction regressor reads the previous update's kinematics; before the first
        # update (or after a reset) the law does not ask for it (mem.has_prev is false)
        kin_prev = self._kin_prev if self._kin_prev is not None else _no_kinematics(
            self._pk, q, qd)
        theta = ctrl.theta_true if ctrl.theta_true is not None else mem.theta_hat
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        x = np.ascontiguousarray(x, dtype=float)
        out = fused.closed_loop_step(
            self._pk, ctrl.config, mem, kin_prev, q, qd, theta, dt, 0.0,
            np.asarray(ref.x, dtype=float), np.asarray(ref.xd, dtype=float), x, fused.X_MEASURED,
            *self._task, 0.01, self._euler)
        (_, _, memory, kin, status, M, x_used, e, xd_r, s, tau_p, u_raw, _, _, tau,
         S_abs) = out
        if status == kernel.RANK_LOST:
            raise ConstraintRankError(f"constraint Jacobian A lost row rank at t = {t:.6f} s")
        S = S_abs - ctrl.S_ref
        theta_hat = memory.theta_hat  # law_begin's estimate, which law_end keeps
        checks = (x_used, e, memory.qd_r, memory.qdd_r, s, tau_p, u_raw, theta_hat,
                  memory.theta_rate, S)
        if status != kernel.OK or not np.isfinite(np.concatenate(checks)).all():
            raise ControllerFaultError(f"non-finite output at t = {t:.6f} s")
        V = float("nan")
        if ctrl.theta_true is not None:
            V = ctrl.lyapunov(M, s, theta_hat)
        alloc = ctrl.allocator.clip(u_raw)
        ctrl.memory = memory
        ctrl.t_prev = t
        ctrl._kin_prev = None  # noqa: SLF001 - the Python path's copy is now out of date
        self._kin_prev = kin
        step = ControlStep(t=t, x=x_used, x_d=np.asarray(ref.x, dtype=float), e=e, xd_r=xd_r,
                           qd_r=memory.qd_r, qdd_r=memory.qdd_r, s=s, tau_p=tau_p, tau=tau,
                           allocation=alloc, theta_hat=theta_hat.copy(),
                           theta_rate=memory.theta_rate, S=S, V=V,
                           saturation_events=ctrl.allocator.events)
        ctrl.last = step
        return step


def _no_kinematics(pk, q: np.ndarray, qd: np.ndarray):
    """Arrays of the kinematics' shapes for the first update, which does not read them."""
    from ccr_model import fast

    return fast.chain_kinematics(pk, np.ascontiguousarray(q, dtype=float),
                                 np.ascontiguousarray(qd, dtype=float))
