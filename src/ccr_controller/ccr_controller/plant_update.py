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

from ccr_model.chain import ClosedChain
from ccr_model.fast.kinematics import chain_kinematics
from ccr_model.rig import BAUMGARTE_TIME
from ccr_model.task import task_node

from . import fused
from .law import ControlStep, ProjectedController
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
        self._task = (chain.task_point.body, task_node(chain))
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
        dt = ctrl.elapsed(t)
        mem = ctrl.memory
        # the prediction regressor reads the previous update's kinematics; before the first
        # update (or after a reset) the law does not ask for it (mem.has_prev is false)
        kin_prev = self._kin_prev if self._kin_prev is not None else _no_kinematics(
            self._pk, q, qd)
        theta = ctrl.theta_true if ctrl.theta_true is not None else mem.theta_hat
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        x = np.ascontiguousarray(x, dtype=float)
        x_d = np.asarray(ref.x, dtype=float)
        out = fused.closed_loop_step(
            self._pk, ctrl.config, mem, kin_prev, q, qd, theta, dt, 0.0, x_d,
            np.asarray(ref.xd, dtype=float), x, fused.X_MEASURED, *self._task,
            BAUMGARTE_TIME, self._euler)  # a step of h = 0: only M is used
        step = ctrl.finish_update(t, out.status, out.memory, x=out.x, x_d=x_d, e=out.e,
                                  xd_r=out.xd_r, s=out.s, tau_p=out.tau_p, u_raw=out.u_raw,
                                  u=out.u, saturated=out.saturated, tau=out.tau,
                                  S=out.S_abs - ctrl.S_ref, mass_true=lambda: out.M)
        self._kin_prev = out.kinematics
        return step


def _no_kinematics(pk, q: np.ndarray, qd: np.ndarray):
    """Arrays of the kinematics' shapes for the first update, which does not read them."""
    return chain_kinematics(pk, np.ascontiguousarray(q, dtype=float),
                            np.ascontiguousarray(qd, dtype=float))
