"""The control law's step, written once: arrays in, arrays out, compiled with numba.

ProjectedController.update (law.py, any chain, model terms from ClosedChain) and the compiled
loops of fused.py (the whole step in one numba call) both run the law through these functions,
so the two paths share every formula, rank check and fallback. One update is

1. ``law_begin``: theta_hat advanced by the previous rate and kept in its bounds, the task error
   e = x_d - x (eq. 35), xdot_r = xdot_d + Lambda e (eq. 36), qdot_r = P J^+ xdot_r (eq. 37),
   qddot_r as the backward difference of qdot_r, s = qdot - qdot_r, and the measured
   acceleration (qdot - qdot_prev) / dt that the prediction-error term needs;
2. the caller evaluates the regressors with its model: Y(q, qdot, qdot_r, qddot_r) (eqs. 33, 41) at
   this state and, for the composite law, Y(q_prev, qdot_prev, qdot_prev, qddot_meas) at the
   previous one (kinematics kept from the previous update, so no extra kinematics pass);
3. ``law_end``: tau_p (eq. 43), the adaptation rate (eq. 46 for the ``paper`` law, the scaled,
   projected composite law otherwise; see adaptation_rate), the least-squares tension allocation
   with clipping, and the new memory.

Faults (a rank-deficient A, non-finite outputs) come back as status codes; the Python wrapper
raises them (ConstraintRankError, ControllerFaultError).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ccr_model.fast import linalg

#: adaptation laws (theta_hat_dot); the paper's eq. 46 and the composite law of adaptation.py
ADAPTATION_LAWS = ("paper", "composite")

#: status codes of law_begin / law_end
OK, RANK_LOST, NON_FINITE = 0, 1, 2

#: how qdot_r is made from xdot_r (LawConfig.task_inverse): the paper's P J^+ (eq. 37), or the
#: pseudoinverse of the constrained task Jacobian, (J P)^+
PROJECTED_INVERSE, CONSTRAINED_INVERSE = 0, 1
TASK_INVERSES = {"projected": PROJECTED_INVERSE, "constrained": CONSTRAINED_INVERSE}


class LawConfig(NamedTuple):
    """Gains, model constants and switches of one controller (constant over a run)."""

    Lambda: np.ndarray  # 3 x 3, eq. 36
    Ks: np.ndarray  # n x n, eq. 43
    Gamma: np.ndarray  # p x p, in theta units (theta_scale already applied)
    K: np.ndarray  # n x n stiffness
    D: np.ndarray  # n x n damping
    F_ext: np.ndarray  # n, known external generalized force
    use_model: bool  # the P Y theta_hat term (False: baseline)
    adapt: bool  # theta_hat moves (False: nominal, oracle, baseline)
    theta_scale: np.ndarray  # p, theta_nom for the composite law (ones for the paper's)
    theta_lo: np.ndarray  # p, lower bounds of theta_hat (-inf: none)
    theta_hi: np.ndarray  # p, upper bounds (+inf: none)
    kappa: float  # weight of the normalized prediction-error term (0: tracking term only)
    filter_time: float  # s, first-order filter of the prediction-error regression
    bound: float  # N, tension bound
    rcond: float  # allocation: relative singular-value cutoff of lstsq
    projector_rcond: float  # rank test of A (ccr_model.fast.linalg.projector)
    task_inverse: int  # PROJECTED_INVERSE (eq. 37) or CONSTRAINED_INVERSE (reference_velocity)


class LawMemory(NamedTuple):
    """What one update leaves for the next."""

    theta_hat: np.ndarray  # p
    theta_rate: np.ndarray  # p, theta_hat_dot of the last update
    qd_r: np.ndarray  # n
    qdd_r: np.ndarray  # n
    has_prev: bool
    Phi_f: np.ndarray  # n x p, filtered P Y of the prediction error
    b_f: np.ndarray  # n, filtered P (tau - K q - D qdot + F_ext)
    has_filter: bool
    P_prev: np.ndarray  # n x n, P of the last update
    f_prev: np.ndarray  # n, F_ext - K q - D qdot of the last update
    tau_prev: np.ndarray  # n, generalized force applied after the last update
    q_prev: np.ndarray  # n, q of the last update
    qd_prev: np.ndarray  # n, qdot of the last update


def initial_memory(theta_hat: np.ndarray, n: int) -> LawMemory:
    """The memory before the first update."""
    p = theta_hat.shape[0]
    return LawMemory(np.array(theta_hat, dtype=float), np.zeros(p), np.zeros(n), np.zeros(n),
                     False, np.zeros((n, p)), np.zeros(n), False, np.zeros((n, n)), np.zeros(n),
                     np.zeros(n), np.zeros(n), np.zeros(n))


@njit(cache=True)
def with_applied_force(mem, tau_prev):
    """The memory with tau_prev (the generalized force that acted after the last update)
    replaced."""
    return LawMemory(mem.theta_hat, mem.theta_rate, mem.qd_r, mem.qdd_r, mem.has_prev, mem.Phi_f,
                     mem.b_f, mem.has_filter, mem.P_prev, mem.f_prev, tau_prev, mem.q_prev,
                     mem.qd_prev)


@njit(cache=True)
def _spd_solve_columns(N, rhs, max_cond):
    """N^-1 rhs (a matrix of right-hand sides) for a symmetric positive definite N by Cholesky,
    and whether N passed: positive definite with (L_max / L_min)^2 < max_cond.

    The squared pivot ratio is a lower bound of cond(N) (every pivot lies between N's extreme
    eigenvalues) that costs nothing beyond the factorization, where an SVD would cost more than
    the solve; it catches every rank loss (a pivot collapses). A badly conditioned N with
    well-spread pivots can pass it, which costs accuracy of the solution, not safety: the
    callers clip and check what they return.
    """
    L, ok = linalg.cholesky_factor(N)
    if not ok:
        return np.zeros(rhs.shape), False
    piv = np.diag(L)
    if not (piv.max() / piv.min()) ** 2 < max_cond:
        return np.zeros(rhs.shape), False
    return linalg.cholesky_solve_factored(L, rhs), True


@njit(cache=True)
def _spd_solve(N, b, max_cond):
    """_spd_solve_columns for one right-hand side b."""
    rhs = np.empty((b.shape[0], 1))
    rhs[:, 0] = b
    x, ok = _spd_solve_columns(N, rhs, max_cond)
    return np.ascontiguousarray(x[:, 0]), ok


@njit(cache=True)
def reference_velocity(P, Jt, xd_r, task_inverse):
    """qdot_r from xdot_r; lstsq where the Gram matrix is singular.

    PROJECTED_INVERSE: qdot_r = P J^+ xdot_r, J^+ = J^T (J J^T)^-1 (eq. 37). It meets
    Assumption 1 (A qdot_r = 0) but not J qdot_r = xdot_r: on the rig J P J^+ has eigenvalues
    of 1e-5 to 2e-3, so xdot_d reaches qdot_r scaled down by that much and Lambda must be 1e5.
    CONSTRAINED_INVERSE: qdot_r = (J P)^+ xdot_r = P J^T (J P J^T)^-1 xdot_r, the least-norm
    constraint-consistent velocity with J qdot_r = xdot_r exactly (J P has full row rank), so
    s -> 0 gives e' + Lambda e -> 0 as Section IV-B states, with Lambda in 1/s.
    """
    n = Jt.shape[1]
    if not (np.all(np.isfinite(xd_r)) and np.all(np.isfinite(Jt))):
        return np.full(n, np.nan)  # LAPACK refuses non-finite input; the caller faults
    if task_inverse == CONSTRAINED_INVERSE:
        Jc = Jt @ P
        w, solved = _spd_solve(Jc @ Jc.T, xd_r, 1e14)
        if solved:
            return Jc.T @ w
        return np.linalg.lstsq(Jc, xd_r)[0]
    w, solved = _spd_solve(Jt @ Jt.T, xd_r, 1e14)
    if solved:
        return P @ (Jt.T @ w)
    return P @ np.linalg.lstsq(Jt, xd_r)[0]


@njit(cache=True)
def least_squares(PB, tau_p, rcond):
    """argmin |PB u - tau_p|: normal equations when PB has full column rank with margin
    (cond(PB^T PB) below 1e8, well inside double precision), else lstsq's minimum-norm solution."""
    m = PB.shape[1]
    if not (np.all(np.isfinite(PB)) and np.all(np.isfinite(tau_p))):
        return np.full(m, np.nan)  # LAPACK refuses non-finite input; the caller faults
    u, solved = _spd_solve(PB.T @ PB, PB.T @ tau_p, 1e8)
    if solved:
        return u
    return np.linalg.lstsq(PB, tau_p, rcond)[0]


@njit(cache=True)
def clip_tensions(u_raw, bound):
    """(u, saturated): u_raw clipped to [-bound, bound], saturated meaning |u_raw| >= bound.
    The one clipping of the control paths (allocate, inside law_end)."""
    return np.minimum(np.maximum(u_raw, -bound), bound), np.abs(u_raw) >= bound


@njit(cache=True)
def allocate(PB, tau_p, bound, rcond):
    """Tensions for the underactuated chain: least squares of P B u = tau_p, clipped.

    Returns (u_raw, u, saturated), saturated meaning |u_raw| >= bound.
    """
    u_raw = least_squares(PB, tau_p, rcond)
    u, saturated = clip_tensions(u_raw, bound)
    return u_raw, u, saturated


@njit(cache=True)
def control_velocity_jacobian(cfg, P, dS, saturated):
    """d(B u)/d qdot of one update: B (P B)^+ (P D - K_s) (eqs. 43 and the allocation), the
    rows of saturated tendons zero (their clipped u does not move).

    The qdot in tau_p's P D qdot and K_s s = K_s (qdot - qdot_r) reaches the tensions through
    the least squares of P B u = tau_p; the regressor term's own dependence on qdot (Coriolis) is
    left out. The linearly implicit model step (fused.py) takes this part of the loop at the new
    velocity: K_s over the lightest inertias of the chain is the stiff part that holds an
    explicit step below 2 ms.
    """
    B = np.ascontiguousarray(dS.T)
    PB = P @ B
    X, ok = _spd_solve_columns(PB.T @ PB, np.ascontiguousarray(PB.T), 1e8)
    if not ok:
        # pinv's result is not typed C-contiguous: X would unify to layout 'A', and the product
        # below copy it (and warn) on every call
        X = np.ascontiguousarray(np.linalg.pinv(PB))
    for t in range(saturated.shape[0]):
        if saturated[t]:
            X[t, :] = 0.0
    return B @ (X @ (P @ cfg.D - cfg.Ks))


@njit(cache=True)
def _clip(theta, lo, hi):
    return np.minimum(np.maximum(theta, lo), hi)


@njit(cache=True)
def adaptation_rate(cfg, theta_hat, Y, P, s, Phi_f, b_f, has_filter):
    """theta_hat_dot.

    With kappa = 0 and no bounds this is eq. 46, -Gamma Y^T P s. Otherwise the composite law
    -Gamma (Y^T P s + kappa Phi_f^T (Phi_f theta_hat - b_f) / m^2) with the prediction-error
    regression Phi theta = b of the projected dynamics (adaptation.py), normalized by
    m^2 = |Phi_f diag(theta_scale)|_F^2, followed by the projection onto the box
    [theta_lo, theta_hi]: a component at a bound whose rate points outward is stopped (the
    projection operator for a diagonal Gamma).
    """
    g = Y.T @ (P @ s)
    if has_filter and cfg.kappa > 0.0:
        m2 = 1e-300
        for i in range(Phi_f.shape[0]):
            for j in range(Phi_f.shape[1]):
                m2 += (Phi_f[i, j] * cfg.theta_scale[j]) ** 2
        g += (cfg.kappa / m2) * (Phi_f.T @ (Phi_f @ theta_hat - b_f))
    rate = -(cfg.Gamma @ g)
    for i in range(rate.shape[0]):
        if ((theta_hat[i] <= cfg.theta_lo[i] and rate[i] < 0.0)
                or (theta_hat[i] >= cfg.theta_hi[i] and rate[i] > 0.0)):
            rate[i] = 0.0
    return rate


@njit(cache=True)
def law_begin(cfg, mem, dt, q, qd, x, x_d, xd_d, Jt, P):
    """Step 1 of an update. Returns (theta_hat, e, xd_r, qd_r, qdd_r, s, qdd_meas, has_pred).

    has_pred says whether the caller must evaluate the prediction regressor
    Y(q_prev, qdot_prev, qdot_prev, qdd_meas) at the previous update's kinematics.
    """
    n = q.shape[0]
    theta_hat = _clip(mem.theta_hat + dt * mem.theta_rate, cfg.theta_lo, cfg.theta_hi)
    e = x_d - x
    xd_r = xd_d + cfg.Lambda @ e
    qd_r = reference_velocity(P, Jt, xd_r, cfg.task_inverse)
    if not mem.has_prev:
        qdd_r = np.zeros(n)
    elif dt > 0.0:
        qdd_r = (qd_r - mem.qd_r) / dt
    else:
        qdd_r = mem.qdd_r.copy()
    s = qd - qd_r
    has_pred = cfg.adapt and cfg.kappa > 0.0 and mem.has_prev and dt > 0.0
    qdd_meas = (qd - mem.qd_prev) / dt if has_pred else np.zeros(n)
    return theta_hat, e, xd_r, qd_r, qdd_r, s, qdd_meas, has_pred


@njit(cache=True)
def law_end(cfg, mem, dt, theta_hat, q, qd, s, qd_r, qdd_r, P, Y, Y_pred, has_pred, dS):
    """Step 3 of an update: tau_p (eq. 43), theta_hat_dot, the tensions and the new memory.

    Y is the regressor at (q, qdot, qdot_r, qddot_r), Y_pred the prediction regressor of the
    previous update's state (used when has_pred), dS the tendon map (m x n, B = dS^T).
    Returns (memory, tau_p, u_raw, u, saturated, tau = B u, status).
    """
    f_now = cfg.F_ext - cfg.K @ q - cfg.D @ qd
    tau_p = -(P @ f_now) - cfg.Ks @ s
    if cfg.use_model:
        tau_p += P @ (Y @ theta_hat)
    Phi_f, b_f, has_filter = mem.Phi_f, mem.b_f, mem.has_filter
    if has_pred:
        Phi = mem.P_prev @ Y_pred
        b = mem.P_prev @ (mem.tau_prev + mem.f_prev)
        if has_filter and cfg.filter_time > 0.0:
            a = dt / (cfg.filter_time + dt)
            Phi_f = Phi_f + a * (Phi - Phi_f)
            b_f = b_f + a * (b - b_f)
        else:
            Phi_f, b_f, has_filter = Phi, b, True
    if cfg.adapt:
        theta_rate = adaptation_rate(cfg, theta_hat, Y, P, s, Phi_f, b_f, has_filter)
    else:
        theta_rate = np.zeros(theta_hat.shape[0])
    B = np.ascontiguousarray(dS.T)
    u_raw, u, saturated = allocate(P @ B, tau_p, cfg.bound, cfg.rcond)
    tau = B @ u
    status = OK
    if not (np.all(np.isfinite(tau_p)) and np.all(np.isfinite(u_raw))
            and np.all(np.isfinite(theta_rate)) and np.all(np.isfinite(theta_hat))):
        status = NON_FINITE
    memory = LawMemory(theta_hat, theta_rate, qd_r, qdd_r, True, Phi_f, b_f, has_filter,
                       P, f_now, tau, q.copy(), qd.copy())
    return memory, tau_p, u_raw, u, saturated, tau, status
