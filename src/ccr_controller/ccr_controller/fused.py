"""The offline closed loop compiled: one numba call per step for plant and controller.

The paper's single loop (Section V), exactly as simulation.py runs it with the control law of
law.py and the plant of ccr_model (that path is the reference this one is tested against):
the chain's kinematics are evaluated once per step and serve the controller (theta_hat) and the
plant (true theta); then the law (eqs. xr_def, u_adapt, theta_dot), the least-squares
allocation with clipping, the Baumgarte KKT solve and one explicit or semi-implicit Euler step.
Used when the run fits it: plant state source, control at every step, a single-stage
integrator, and a task point on a kinematic node (the rig's midpoint is a Gauss point).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccr_model import fast
from ccr_model.chain import ClosedChain

from .terms import tendon_force_is_linear

MODE_CODES = {"adaptive": 0, "nominal": 1, "baseline": 2}
INTEGRATOR_CODES = {"euler": 0, "semi_implicit": 1}


def task_node(chain: ClosedChain) -> int | None:
    """Index of the kinematic node at the task point, or None when it lies between nodes."""
    tp = chain.task_point
    nodes = chain.bodies[tp.body].nodes
    k = int(np.argmin(np.abs(nodes - tp.X)))
    return k if abs(nodes[k] - tp.X) <= 1e-12 else None


def supports(chain: ClosedChain) -> bool:
    """Whether the compiled kernels model this chain exactly: the fast backend, closed loops,
    tendon forces linear in u (bending-only bases) and the task point on a kinematic node."""
    return (chain.backend == "fast" and chain.n_c > 0 and tendon_force_is_linear(chain)
            and task_node(chain) is not None)


@njit(cache=True)
def _least_squares(PB, tau_p, rcond):
    """argmin |PB u - tau_p| (allocation.TensionAllocator.solve).

    By the normal equations when PB has full column rank with margin (cond^2 well inside
    double precision), else by lstsq's minimum-norm solution as the reference does.
    """
    N = PB.T @ PB
    try:
        rhs = np.empty((N.shape[0], 1))
        rhs[:, 0] = PB.T @ tau_p
        u = fast.cholesky_solve(N, rhs)[:, 0]
        if np.linalg.cond(N) < 1e8:
            return u
    except Exception:  # noqa: BLE001 - numba raises LinAlgError for a non-SPD N
        pass
    return np.linalg.lstsq(PB, tau_p, rcond)[0]


@njit(cache=True)
def closed_loop_step(pk, q, qd, theta_true, theta_hat_prev, theta_rate_prev, qd_r_prev,
                     qdd_r_prev, has_prev, dt_ctrl, h, x_d, xd_d, Lambda, Ks, Gamma, Gamma_inv,
                     mode, bound, rcond, S_ref, F_ext, task_body, task_node, baumgarte_time,
                     integrator, x_meas, use_meas):
    """One step of the loop; returns the new state, the controller's memory and the outputs.

    dt_ctrl is the time since the previous control update (0 at the first), h the plant step;
    with use_meas the error uses the measured midpoint x_meas instead of the model's (the `model`
    state source). Returns (q, qd, theta_hat, theta_rate, qd_r, qdd_r, x, e, u, saturated,
    S - S_ref, V, xd_r, s, tau_p, u_raw, tau).
    """
    K, D = pk[22], pk[23]
    offset, ndof = pk[7], pk[8]
    n = q.shape[0]
    G, J, Jd = fast.chain_kinematics(pk, q, qd)
    # task point x and its Jacobian R J_v (eq. e_def)
    o, nb = offset[task_body], ndof[task_body]
    Rt = np.ascontiguousarray(G[task_body, task_node, :3, :3])
    x = x_meas.copy() if use_meas else G[task_body, task_node, :3, 3].copy()
    Jt = np.zeros((3, n))
    Jt[:, o:o + nb] = Rt @ np.ascontiguousarray(J[task_body, task_node, 3:, :nb])
    theta_hat = theta_hat_prev + dt_ctrl * theta_rate_prev
    e = x_d - x
    xd_r = xd_d + Lambda @ e
    A, Adot_qd, e_c = fast.constraint_terms(pk, G, J, Jd, qd)
    # P = I - A^+ A with A^+ = A^T (A A^T)^-1 (Lemma 1; A has full row rank)
    P = np.eye(n) - A.T @ fast.cholesky_solve(A @ A.T, A)
    qd_r = P @ (Jt.T @ np.linalg.solve(Jt @ Jt.T, xd_r))
    if not has_prev:
        qdd_r = np.zeros(n)
    elif dt_ctrl > 0.0:
        qdd_r = (qd_r - qd_r_prev) / dt_ctrl
    else:
        qdd_r = qdd_r_prev.copy()
    s = qd - qd_r
    tau_p = P @ (K @ q + D @ qd - F_ext) - Ks @ s
    theta_rate = np.zeros(theta_hat.shape[0])
    if mode != 2:
        Y = fast.chain_regressor(pk, G, J, Jd, qd, qd_r, qdd_r)
        tau_p = tau_p + P @ (Y @ theta_hat)
        if mode == 0:
            theta_rate = -Gamma @ (Y.T @ (P @ s))
    S_abs, dS = fast.tendon_terms(pk, q, np.ones(S_ref.shape[0]))
    PB = P @ dS.T
    u_raw = _least_squares(PB, tau_p, rcond)
    u = np.minimum(np.maximum(u_raw, -bound), bound)
    saturated = np.abs(u_raw) >= bound
    # the plant, with the true inertia and the clipped tensions
    M, f = fast.inertial_terms(pk, G, J, Jd, q, qd, theta_true)
    tau = dS.T @ u  # tendons linear in u for this loop (simulation._fused_eligible)
    f += tau
    qdd, _ = fast.kkt_accelerations(M, f, A, Adot_qd, e_c, qd, baumgarte_time)
    tt = theta_hat - theta_true
    V = 0.5 * (s @ (M @ s)) + 0.5 * (tt @ (Gamma_inv @ tt))
    if integrator == 0:
        q_new = q + h * qd
        qd_new = qd + h * qdd
    else:
        qd_new = qd + h * qdd
        q_new = q + h * qd_new
    return (q_new, qd_new, theta_hat, theta_rate, qd_r, qdd_r, x, e, u, saturated,
            S_abs - S_ref, V, xd_r, s, tau_p, u_raw, tau)



@njit(cache=True)
def run_closed_loop(pk, q0, theta_true, theta_init, x_d, xd_d, h, Lambda, Ks, Gamma, Gamma_inv,
                    mode, bound, rcond, S_ref, F_ext, task_body, task_node, baumgarte_time,
                    integrator, rec, out_t, out_x, out_xd, out_e, out_u, out_sat, out_S,
                    out_theta, out_V):
    """The whole run: x_d[k], xd_d[k] sampled at t = k h; every rec-th step recorded.

    Returns (steps done, records written, saturation events, status): status 0 ok,
    1 non-finite controller output, 2 non-finite plant state.
    """
    n = q0.shape[0]
    q = q0.copy()
    qd = np.zeros(n)
    theta_hat = theta_init.copy()
    theta_rate = np.zeros(theta_init.shape[0])
    qd_r = np.zeros(n)
    qdd_r = np.zeros(n)
    m = S_ref.shape[0]
    previous = np.zeros(m, dtype=np.bool_)
    events = 0
    r = 0
    n_steps = x_d.shape[0] - 1
    k_done = 0
    for k in range(n_steps + 1):
        out = closed_loop_step(pk, q, qd, theta_true, theta_hat, theta_rate, qd_r, qdd_r, k > 0,
                               h if k > 0 else 0.0, h, x_d[k], xd_d[k], Lambda, Ks, Gamma,
                               Gamma_inv, mode, bound, rcond, S_ref, F_ext, task_body,
                               task_node, baumgarte_time, integrator, x_d[k], False)
        q_new, qd_new, theta_hat, theta_rate, qd_r, qdd_r, x, e, u, saturated, S_now, V = out[:12]
        for t in range(m):
            if saturated[t] and not previous[t]:
                events += 1
            previous[t] = saturated[t]
        if not (np.isfinite(V) and np.all(np.isfinite(u)) and np.all(np.isfinite(theta_hat))):
            return k_done, r, events, 1
        if k % rec == 0 and r < out_t.shape[0]:
            out_t[r] = k * h
            out_x[r] = x
            out_xd[r] = x_d[k]
            out_e[r] = e
            out_u[r] = u
            out_sat[r] = saturated
            out_S[r] = S_now
            out_theta[r] = theta_hat
            out_V[r] = V
            r += 1
        k_done = k
        if k == n_steps:
            break
        q, qd = q_new, qd_new
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return k_done, r, events, 2
    return k_done, r, events, 0


@njit(cache=True)
def run_model_period(pk, q, qd, theta_model, theta_hat, theta_rate, qd_r, qdd_r, has_prev,
                     dt_first, h, x_d, xd_d, x_meas, Lambda, Ks, Gamma, Gamma_inv, mode, bound,
                     rcond, S_ref, F_ext, task_body, task_node, baumgarte_time, integrator,
                     previous):
    """The `model` state source over one measurement period (ModelPropagator.advance).

    Substep k updates the law at x_d[k] with the measured midpoint held in e and integrates the
    controller's model (theta_model). Returns the state at the end, the state of the last
    update, that update's outputs and the saturation transitions per tendon.
    """
    m = S_ref.shape[0]
    events = np.zeros(m, dtype=np.int64)
    q_last = q.copy()
    qd_last = qd.copy()
    out = closed_loop_step(pk, q, qd, theta_model, theta_hat, theta_rate, qd_r, qdd_r,
                           has_prev, dt_first, h, x_d[0], xd_d[0], Lambda, Ks, Gamma, Gamma_inv,
                           mode, bound, rcond, S_ref, F_ext, task_body, task_node,
                           baumgarte_time, integrator, x_meas, True)
    for k in range(x_d.shape[0]):
        if k > 0:
            out = closed_loop_step(pk, q, qd, theta_model, out[2], out[3], out[4], out[5], True,
                                   h, h, x_d[k], xd_d[k], Lambda, Ks, Gamma, Gamma_inv, mode,
                                   bound, rcond, S_ref, F_ext, task_body, task_node,
                                   baumgarte_time, integrator, x_meas, True)
        saturated = out[9]
        for t in range(m):
            if saturated[t] and not previous[t]:
                events[t] += 1
            previous[t] = saturated[t]
        q_last = q
        qd_last = qd
        q = out[0]
        qd = out[1]
    return q, qd, q_last, qd_last, out, events, previous
