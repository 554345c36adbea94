"""The offline closed loop compiled: one numba call per run (or per measurement period).

The paper's single loop (Section V) as simulation.py runs it with ProjectedController and the
plant of ccr_model (that path is the reference this one is tested against), with the same law:
both run kernel.py's law_begin / law_end. Per step the chain's kinematics are evaluated once and
serve the controller (theta_hat) and the plant (true theta); the previous step's kinematics give
the composite law its prediction regressor. Then the plant's step (ccr_model.fast.plant's
plant_step: the Baumgarte KKT solve and one step of the integrator, the law's force held over
it) or the linearly implicit step of the controller's own model. Used when the run fits it:
plant state source, control at every step, tendon forces linear in u, and a task point on a
kinematic node (the rig's midpoint is a Gauss point); and for the `model` state source's
periods (run_model_period).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ccr_model.chain import ClosedChain
from ccr_model.fast import constraints, dynamics, kinematics, linalg, plant, tendons
from ccr_model.fast.integrators import INTEGRATOR_CODES as PLANT_INTEGRATORS
from ccr_model.task import task_node
from ccr_model.tendons import force_is_linear

from . import kernel
from .allocation import count_transitions

#: integrator codes of closed_loop_step: the plant's (ccr_model.fast.integrators: the
#: single-stage ones and classical RK4, the law's force held over the step) and the model
#: source's linearly implicit step (_implicit_step)
LINEAR_IMPLICIT = max(PLANT_INTEGRATORS.values()) + 1
INTEGRATOR_CODES = {**PLANT_INTEGRATORS, "linear_implicit": LINEAR_IMPLICIT}

#: status codes of a run: 0 ok, then kernel.RANK_LOST, kernel.NON_FINITE (controller), and
PLANT_NON_FINITE = 3
#: closed_loop_step's x_source: which midpoint the error e = x_d - x uses
X_MODEL = 0
X_MEASURED = 1
X_OBSERVED = 2


class LoopStep(NamedTuple):
    """What closed_loop_step computed: the state after the step, the law's memory and outputs."""

    q: np.ndarray  # state after the step
    qd: np.ndarray
    memory: kernel.LawMemory
    kinematics: tuple  # (G, J, Jd) at the state before the step (the next prediction's)
    status: int
    M: np.ndarray  # M(q, theta_plant) before the step
    x: np.ndarray  # the midpoint in e
    x_model: np.ndarray  # the state's own midpoint (the task point)
    e: np.ndarray
    xd_r: np.ndarray
    s: np.ndarray
    tau_p: np.ndarray
    u_raw: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    tau: np.ndarray  # B u, the law's generalized force held over the step
    S_abs: np.ndarray  # tendon displacements of the state before the step


class ModelPeriod(NamedTuple):
    """run_model_period's result: the model at the period's end and its last update."""

    q: np.ndarray
    qd: np.ndarray
    q_last: np.ndarray  # the state of the last update
    qd_last: np.ndarray
    last: LoopStep
    memory: kernel.LawMemory
    status: int
    events: np.ndarray  # saturation transitions per tendon in the period
    previous: np.ndarray  # saturated flags of the last update
    x_model: np.ndarray  # (substeps, 3) the model's midpoint at each substep's start
    S_end: np.ndarray  # tendon displacements at the period's end


def supports(chain: ClosedChain) -> bool:
    """Whether the compiled kernels model this chain exactly: the fast backend, tendon forces
    linear in u (bending-only bases) and the task point on a kinematic node."""
    return (chain.backend == "fast" and force_is_linear(chain)
            and task_node(chain) is not None)


@njit(cache=True)
def _implicit_step(pk, G, J, Jd, constraint_terms, q, qd, theta, tau, Fv, baumgarte_time, h):
    """The linearly implicit step of the controller's model under the law (linearized backward
    Euler in the velocity): (M - h Fv) qdd = f(q, qd) + tau + A^T lambda with the Baumgarte
    closure, then qd' = qd + h qdd, q' = q + h qd'. Fv = dF/dqdot of the loop's velocity
    feedback (the model's damping and kernel.control_velocity_jacobian), so those act at the
    new velocity and their fast modes cannot grow; the rest of the law is held over the step.
    Returns (q, qd, M(q))."""
    M, f = dynamics.inertial_terms(pk, G, J, Jd, q, qd, theta)
    A, Adot_qd, e_c = constraint_terms
    qdd = linalg.kkt_accelerations_general(M - h * Fv, f + tau, A, Adot_qd, e_c, qd,
                                           baumgarte_time)
    qd_new = qd + h * qdd
    return q + h * qd_new, qd_new, M


@njit(cache=True)
def closed_loop_step(pk, cfg, mem, kin_prev, q, qd, theta_plant, dt_ctrl, h, x_d, xd_d,
                     x_meas, x_source, task_body, task_node, baumgarte_time, integrator):
    """One step of the loop: the law (kernel.py) at (q, qd), then the plant over h.

    kin_prev = (G, J, Jd) of the previous update (for the prediction regressor). dt_ctrl is the
    time since the previous update (0 at the first). x_source says which midpoint the error
    uses: X_MODEL (the model's own), X_MEASURED (x_meas, held: the `model` state source) or
    X_OBSERVED (the model's plus the offset x_meas: the `model` source with its observer).
    Returns a LoopStep.
    """
    n = q.shape[0]
    p = mem.theta_hat.shape[0]
    G, J, Jd = kinematics.chain_kinematics(pk, q, qd)
    x_model, Jt = kinematics.task_point(pk, G, J, task_body, task_node)
    if x_source == X_MEASURED:
        x = x_meas.copy()
    elif x_source == X_OBSERVED:
        x = x_model + x_meas
    else:
        x = x_model.copy()
    con = constraints.constraint_terms(pk, G, J, Jd, qd)
    A, _, _ = con
    P, ok = linalg.projector(A, cfg.projector_rcond)
    S_abs, dS = tendons.tendon_terms(pk, q, np.ones(pk.t_body.shape[0]))
    m = dS.shape[0]
    if not ok:
        return LoopStep(q, qd, mem, (G, J, Jd), kernel.RANK_LOST, np.zeros((n, n)), x, x_model,
                        np.zeros(3), np.zeros(3), np.zeros(n), np.zeros(n), np.zeros(m),
                        np.zeros(m), np.zeros(m, dtype=np.bool_), np.zeros(n), S_abs)
    theta_hat, e, xd_r, qd_r, qdd_r, s, qdd_meas, has_pred = kernel.law_begin(
        cfg, mem, dt_ctrl, q, qd, x, x_d, xd_d, Jt, P)
    if cfg.use_model:
        Y = dynamics.chain_regressor(pk, G, J, Jd, qd, qd_r, qdd_r)
    else:
        Y = np.zeros((n, p))
    if has_pred:
        Gp, Jp, Jdp = kin_prev
        Y_pred = dynamics.chain_regressor(pk, Gp, Jp, Jdp, mem.qd_prev, mem.qd_prev, qdd_meas)
    else:
        Y_pred = np.zeros((n, p))
    memory, tau_p, u_raw, u, saturated, tau, status = kernel.law_end(
        cfg, mem, dt_ctrl, theta_hat, q, qd, s, qd_r, qdd_r, P, Y, Y_pred, has_pred, dS)
    if integrator == LINEAR_IMPLICIT:
        Fv = kernel.control_velocity_jacobian(cfg, P, dS, saturated) - cfg.D
        q_new, qd_new, M = _implicit_step(pk, G, J, Jd, con, q, qd, theta_plant, tau, Fv,
                                          baumgarte_time, h)
        # what acted over the step beside the explicit f(q, qd): the law's force plus the
        # implicit part, so that the prediction error of the next update sees the model's
        # own dynamics exactly (theta_hat stays put on a model at its own parameters)
        memory = kernel.with_applied_force(memory, tau + Fv @ (qd_new - qd))
    else:
        q_new, qd_new, M = plant.plant_step(pk, G, J, Jd, con, q, qd, theta_plant, tau,
                                            baumgarte_time, integrator, h)
    return LoopStep(q_new, qd_new, memory, (G, J, Jd), status, M, x, x_model, e, xd_r, s, tau_p,
                    u_raw, u, saturated, tau, S_abs)


@njit(cache=True)
def run_closed_loop(pk, cfg, mem, q0, theta_true, Gamma_inv, x_d, xd_d, h, S_ref, task_body,
                    task_node, baumgarte_time, integrator, rec, out_t, out_x, out_xd, out_e,
                    out_u, out_sat, out_S, out_theta, out_V):
    """The whole run: x_d[k], xd_d[k] sampled at t = k h; every rec-th step recorded.

    Returns (steps done, records written, saturation events, status): status 0 ok,
    kernel.RANK_LOST, kernel.NON_FINITE (controller output) or PLANT_NON_FINITE.
    """
    n = q0.shape[0]
    q = q0.copy()
    qd = np.zeros(n)
    m = S_ref.shape[0]
    previous = np.zeros(m, dtype=np.bool_)
    events = np.zeros(m, dtype=np.int64)
    r = 0
    n_steps = x_d.shape[0] - 1
    k_done = 0
    kin = kinematics.chain_kinematics(pk, q, qd)
    for k in range(n_steps + 1):
        out = closed_loop_step(pk, cfg, mem, kin, q, qd, theta_true, h if k > 0 else 0.0, h,
                               x_d[k], xd_d[k], x_d[k], X_MODEL, task_body, task_node,
                               baumgarte_time, integrator)
        kin = out.kinematics
        if out.status != 0:
            return k_done, r, events.sum(), out.status
        count_transitions(out.saturated, previous, events)
        tt = out.memory.theta_hat - theta_true
        V = 0.5 * (out.s @ (out.M @ out.s)) + 0.5 * (tt @ (Gamma_inv @ tt))
        if not np.isfinite(V):
            return k_done, r, events.sum(), kernel.NON_FINITE
        mem = out.memory
        if k % rec == 0 and r < out_t.shape[0]:
            out_t[r] = k * h
            out_x[r] = out.x
            out_xd[r] = x_d[k]
            out_e[r] = out.e
            out_u[r] = out.u
            out_sat[r] = out.saturated
            out_S[r] = out.S_abs - S_ref
            out_theta[r] = mem.theta_hat
            out_V[r] = V
            r += 1
        k_done = k
        if k == n_steps:
            break
        q, qd = out.q, out.qd
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return k_done, r, events.sum(), PLANT_NON_FINITE
    return k_done, r, events.sum(), 0


@njit(cache=True)
def run_model_period(pk, cfg, mem, q, qd, theta_model, dt_first, h, x_d, xd_d, x_meas,
                     x_source, task_body, task_node, baumgarte_time, integrator, previous):
    """The `model` state source over one measurement period (ModelPropagator.advance).

    Substep k updates the law at x_d[k] with the midpoint of x_source (closed_loop_step: the
    measured one held, or the model's plus the observer's offset x_meas) in e and integrates
    the controller's model (theta_model). Returns a ModelPeriod: the state at the end, the
    state and outputs of the last update, the memory, the status, the saturation transitions
    per tendon, the model's midpoint at every substep and the displacements at the end.
    """
    m = previous.shape[0]
    n_sub = x_d.shape[0]
    events = np.zeros(m, dtype=np.int64)
    x_model = np.zeros((n_sub, 3))
    q_last = q.copy()
    qd_last = qd.copy()
    kin = kinematics.chain_kinematics(pk, mem.q_prev, mem.qd_prev)
    out = closed_loop_step(pk, cfg, mem, kin, q, qd, theta_model, dt_first, h, x_d[0], xd_d[0],
                           x_meas, x_source, task_body, task_node, baumgarte_time, integrator)
    for k in range(n_sub):
        if k > 0:
            out = closed_loop_step(pk, cfg, mem, kin, q, qd, theta_model, h, h, x_d[k],
                                   xd_d[k], x_meas, x_source, task_body, task_node,
                                   baumgarte_time, integrator)
        x_model[k] = out.x_model
        if out.status != 0:
            return ModelPeriod(q, qd, q_last, qd_last, out, mem, out.status, events, previous,
                               x_model, out.S_abs)
        mem = out.memory
        kin = out.kinematics
        count_transitions(out.saturated, previous, events)
        q_last = q
        qd_last = qd
        q = out.q
        qd = out.qd
    S_end, _ = tendons.tendon_terms(pk, q, np.ones(pk.t_body.shape[0]))
    return ModelPeriod(q, qd, q_last, qd_last, out, mem, 0, events, previous, x_model, S_end)
