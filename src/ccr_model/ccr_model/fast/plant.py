"""The plant compiled on a packed chain: its accelerations under signed pair tensions, and one
step of an integrator under a generalized force held over the step (the offline loop's and the
controller's model steps, ccr_controller/fused.py)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .constraints import constraint_terms
from .dynamics import accelerations
from .integrators import RK4, rk4_slope, step_state
from .kinematics import chain_kinematics
from .tendons import tendon_generalized_force


@njit(cache=True)
def plant_accelerations(pk, q, qd, theta, u, baumgarte_time):
    """qdd, lambda and e of the closed chain under pair tensions u (Plant.accelerations)."""
    G, J, Jd = chain_kinematics(pk, q, qd)
    constraints = constraint_terms(pk, G, J, Jd, qd)
    tau = tendon_generalized_force(pk, q, u)
    qdd, lam, _ = accelerations(pk, G, J, Jd, constraints, q, qd, theta, tau, baumgarte_time)
    return qdd, lam, constraints[2]


@njit(cache=True)
def _stage_accelerations(pk, q, qd, theta, tau, baumgarte_time):
    """qddot at an intermediate RK4 state (its own kinematics)."""
    G, J, Jd = chain_kinematics(pk, q, qd)
    return accelerations(pk, G, J, Jd, constraint_terms(pk, G, J, Jd, qd), q, qd, theta, tau,
                         baumgarte_time)[0]


@njit(cache=True)
def plant_step(pk, G, J, Jd, constraints, q, qd, theta, tau, baumgarte_time, integrator, h):
    """One step of ``integrator`` (integrators' codes) from (q, qd), whose kinematics and
    constraint terms are given, under the generalized force tau held over the step; returns
    (q, qd, M(q))."""
    qdd, _, M = accelerations(pk, G, J, Jd, constraints, q, qd, theta, tau, baumgarte_time)
    if integrator != RK4:
        q_new, qd_new = step_state(integrator, q, qd, qdd, h)
        return q_new, qd_new, M
    V = np.empty((4, q.shape[0]))
    Acc = np.empty((4, q.shape[0]))
    qs, vs = q, qd
    for stage in range(4):
        a = qdd if stage == 0 else _stage_accelerations(pk, qs, vs, theta, tau, baumgarte_time)
        qs, vs = rk4_slope(q, qd, V, Acc, stage, vs, a, h)
    return qs, vs, M
