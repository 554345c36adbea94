"""Linear stability of the sampled closed loop: the evidence behind the default gains and steps.

The loop of the offline harness and of the controller's own model (the law held over each step,
then one step of the integrator) is a map z_k+1 = F(z_k) on z = (q, qdot, qdot_r of the previous
update). About a rest state where the law's output balances the plant (the zero-tension
equilibrium with x_d at its midpoint, exact model, nominal mode, no tension bound) its Jacobian,
by central differences, has a spectral radius below 1 exactly when small errors die out.
Adaptation is left out (theta_hat frozen): it adds neutral directions, not the sampled-data
instability this measures. F is fused.closed_loop_step itself, the step the offline loop and
the model source run, so the check holds for the integrators as shipped.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ccr_model.chain import ClosedChain
from ccr_model.fast.kinematics import chain_kinematics
from ccr_model.state import ChainState
from ccr_model.task import task, task_node

from . import fused, kernel
from .gains import Gains
from .law import ProjectedController

#: a bound no tension reaches in the linearization (clipping is not linear)
_NO_BOUND = 1e12


def step_map(chain: ClosedChain, gains: Gains, dt: float, x_target: np.ndarray,
             integrator: str = "euler", task_inverse: str = "projected", mode: str = "nominal",
             baumgarte_time: float = 0.01) -> Callable[[np.ndarray], np.ndarray]:
    """F(z) for z = (q, qdot, qdot_r_prev): one control update, with the error on the state's
    own midpoint, and one step of ``integrator`` (fused.INTEGRATOR_CODES)."""
    if not fused.supports(chain):
        raise ValueError("the stability map runs fused.closed_loop_step: the chain must be one "
                         "it supports (fused.supports)")
    n = chain.n
    theta = chain.theta_nominal
    ctrl = ProjectedController(chain, gains, mode, tension_bound=_NO_BOUND,
                               task_inverse=task_inverse)
    pk = chain.pack()
    at = (chain.task_point.body, task_node(chain))
    code = fused.INTEGRATOR_CODES[integrator]
    x_target = np.asarray(x_target, dtype=float)
    still = np.zeros(3)

    def F(z: np.ndarray) -> np.ndarray:
        q, qd, qdr = z[:n].copy(), z[n:2 * n].copy(), z[2 * n:].copy()
        # the previous update, one step ago, produced qdr (ProjectedController.set_history)
        mem = kernel.initial_memory(theta, n)._replace(qd_r=qdr, has_prev=True,
                                                       qd_prev=np.zeros(n))
        kin = chain_kinematics(pk, q, qd)  # read only by the composite law's prediction
        out = fused.closed_loop_step(pk, ctrl.config, mem, kin, q, qd, theta, dt, dt, x_target,
                                     still, x_target, fused.X_MODEL, *at, baumgarte_time, code)
        return np.concatenate([out.q, out.qd, out.memory.qd_r])

    return F


def spectral_radius(chain: ClosedChain, q_rest: np.ndarray, gains: Gains, dt: float,
                    mode: str = "nominal", integrator: str = "euler",
                    task_inverse: str = "projected") -> tuple[float, np.ndarray]:
    """Largest |eigenvalue| of the loop's Jacobian about the rest state q_rest, and all of them."""
    n = chain.n
    x_rest = task(chain, ChainState(chain, q_rest)).x
    F = step_map(chain, gains, dt, x_rest, integrator=integrator, task_inverse=task_inverse,
                 mode=mode)
    z0 = np.concatenate([q_rest, np.zeros(2 * n)])
    Jm = np.zeros((3 * n, 3 * n))
    for i in range(3 * n):
        h = 1e-7 if i < n else 1e-6
        dz = np.zeros(3 * n)
        dz[i] = h
        Jm[:, i] = (F(z0 + dz) - F(z0 - dz)) / (2 * h)
    ev = np.linalg.eigvals(Jm)
    return float(np.abs(ev).max()), ev
