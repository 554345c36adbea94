"""The dynamic terms compiled: per body (M, C, F_g and the regressor, backend_fast's), their
assembly over a packed chain (M and every force but the tendons' and the reactions', the
regressor), and the accelerations from them through the KKT solve."""

from __future__ import annotations

import numpy as np
from numba import njit

from .linalg import kkt_accelerations
from .se3 import mv


@njit(cache=True)
def _abar_mul(mu, x):
    """Abar(mu) x = [mu_w x x_w + mu_v x x_v; mu_v x x_w]."""
    out = np.empty(6)
    _abar_mul_into(mu, x, out)
    return out


@njit(cache=True)
def _abar_mul_into(mu, x, out):
    """out = Abar(mu) x (_abar_mul without allocating)."""
    out[0] = mu[1] * x[2] - mu[2] * x[1] + mu[4] * x[5] - mu[5] * x[4]
    out[1] = mu[2] * x[0] - mu[0] * x[2] + mu[5] * x[3] - mu[3] * x[5]
    out[2] = mu[0] * x[1] - mu[1] * x[0] + mu[3] * x[4] - mu[4] * x[3]
    out[3] = mu[4] * x[2] - mu[5] * x[1]
    out[4] = mu[5] * x[0] - mu[3] * x[2]
    out[5] = mu[3] * x[1] - mu[4] * x[0]


@njit(cache=True)
def body_mass(J, w, ms):
    """sum_i w_i J_i^T diag(ms) J_i over quadrature nodes J (N, 6, nb)."""
    N, _, nb = J.shape
    M = np.zeros((nb, nb))
    for i in range(N):
        for a in range(6):
            f = w[i] * ms[a]
            for k in range(nb):
                jk = J[i, a, k] * f
                if jk != 0.0:
                    for m in range(nb):
                        M[k, m] += jk * J[i, a, m]
    return M


@njit(cache=True)
def body_coriolis(J, Jd, w, ms, qd):
    """sum_i w_i J_i^T (M_s Jdot_i - Abar(M_s eta_i) J_i) (Lemma-2 factorization)."""
    N, _, nb = J.shape
    C = np.zeros((nb, nb))
    X = np.zeros((6, nb))
    for i in range(N):
        eta = mv(J[i], qd)
        mu = ms * eta
        for m in range(nb):
            col = _abar_mul(mu, J[i, :, m].copy())
            for a in range(6):
                X[a, m] = ms[a] * Jd[i, a, m] - col[a]
        for k in range(nb):
            for a in range(6):
                jk = w[i] * J[i, a, k]
                if jk != 0.0:
                    for m in range(nb):
                        C[k, m] += jk * X[a, m]
    return C


@njit(cache=True)
def body_gravity(J, R, w, rho_A, gravity):
    """sum_i w_i rho A J_v,i^T R_i^T gravity."""
    N, _, nb = J.shape
    F = np.zeros(nb)
    for i in range(N):
        a = np.zeros(3)
        for r in range(3):
            a[r] = R[i, 0, r] * gravity[0] + R[i, 1, r] * gravity[1] + R[i, 2, r] * gravity[2]
        for k in range(nb):
            F[k] += w[i] * rho_A * (J[i, 3, k] * a[0] + J[i, 4, k] * a[1] + J[i, 5, k] * a[2])
    return F


@njit(cache=True)
def body_regressor(J, Jd, R, w, qd, qdr, qddr, gravity):
    """Y of one body (nb x 4): columns for rho Jx, rho Jy, rho Jz, rho A.

    Per point the wrench that parameter p multiplies is E_p alpha - Abar(E_p eta) beta with
    alpha = J qddr + Jdot qdr - [0; R^T g], beta = J qdr (ccr_model.dynamics.regressor).
    """
    N = J.shape[0]
    nb = J.shape[2]
    Y = np.zeros((nb, 4))
    Z = np.empty((6, 4))
    eta = np.empty(6)
    beta = np.empty(6)
    alpha = np.empty(6)
    for i in range(N):
        for a in range(6):
            s_e = 0.0
            s_b = 0.0
            s_a = 0.0
            for k in range(nb):
                jak = J[i, a, k]
                s_e += jak * qd[k]
                s_b += jak * qdr[k]
                s_a += jak * qddr[k] + Jd[i, a, k] * qdr[k]
            eta[a] = s_e
            beta[a] = s_b
            alpha[a] = s_a
        for r in range(3):
            alpha[3 + r] -= (R[i, 0, r] * gravity[0] + R[i, 1, r] * gravity[1]
                             + R[i, 2, r] * gravity[2])
        # p < 3: mu = eta_p e_p (angular), Abar(mu) beta = [mu_w x beta_w; 0]
        Z[:, :] = 0.0
        b0, b1, b2 = beta[0], beta[1], beta[2]
        Z[0, 0] = alpha[0]
        Z[1, 0] = eta[0] * b2
        Z[2, 0] = -eta[0] * b1
        Z[0, 1] = -eta[1] * b2
        Z[1, 1] = alpha[1]
        Z[2, 1] = eta[1] * b0
        Z[0, 2] = eta[2] * b1
        Z[1, 2] = -eta[2] * b0
        Z[2, 2] = alpha[2]
        # p = 3: mu = [0; eta_v], Abar(mu) beta = [eta_v x beta_v; eta_v x beta_w]
        v0, v1, v2 = eta[3], eta[4], eta[5]
        c0, c1, c2 = beta[3], beta[4], beta[5]
        Z[0, 3] = -(v1 * c2 - v2 * c1)
        Z[1, 3] = -(v2 * c0 - v0 * c2)
        Z[2, 3] = -(v0 * c1 - v1 * c0)
        Z[3, 3] = alpha[3] - (v1 * b2 - v2 * b1)
        Z[4, 3] = alpha[4] - (v2 * b0 - v0 * b2)
        Z[5, 3] = alpha[5] - (v0 * b1 - v1 * b0)
        wi = w[i]
        for k in range(nb):
            for a in range(6):
                jk = wi * J[i, a, k]
                if jk != 0.0:
                    for p in range(4):
                        Y[k, p] += jk * Z[a, p]
    return Y


@njit(cache=True)
def chain_regressor(pk, G, J, Jd, qd, qdr, qddr):
    """Y (n x 4 nbod) from padded kinematics (ccr_model.dynamics.regressor)."""
    offset, ndof, quad_w, nq, gravity = pk.offset, pk.ndof, pk.quad_w, pk.nq, pk.gravity
    nbod = offset.shape[0]
    Y = np.zeros((qd.shape[0], 4 * nbod))
    for b in range(nbod):
        o, nb, npt = offset[b], ndof[b], nq[b]
        Y[o:o + nb, 4 * b:4 * b + 4] = body_regressor(
            J[b, 1:npt + 1, :, :nb], Jd[b, 1:npt + 1, :, :nb], G[b, 1:npt + 1, :3, :3],
            quad_w[b, :npt], qd[o:o + nb], qdr[o:o + nb], qddr[o:o + nb], gravity)
    return Y


@njit(cache=True)
def inertial_terms(pk, G, J, Jd, q, qd, theta):
    """M(theta) and f = F_g - K q - D qd - C qd (all but tendons and reactions)."""
    (free, base_pose, phi_z, steps, nsteps, ns, nbase, offset, ndof, quad_w, nq, phi_quad,
     ja_body, ja_node, jb_body, jb_node, j_adinv, j_off, j_world, t_body, t_r, t_paired,
     K, D, gravity) = pk
    n = q.shape[0]
    nbod = free.shape[0]
    M = np.zeros((n, n))
    f = np.zeros(n)
    for i in range(n):
        s = 0.0
        for k in range(n):
            s -= K[i, k] * q[k] + D[i, k] * qd[k]
        f[i] = s
    ms = np.empty(6)
    eta = np.empty(6)
    acc = np.empty(6)
    wrench = np.empty(6)
    mu = np.empty(6)
    ab = np.empty(6)
    for b in range(nbod):
        o, nb, npt = offset[b], ndof[b], nq[b]
        ms[0] = theta[4 * b]
        ms[1] = theta[4 * b + 1]
        ms[2] = theta[4 * b + 2]
        ms[3] = theta[4 * b + 3]
        ms[4] = theta[4 * b + 3]
        ms[5] = theta[4 * b + 3]
        for p in range(npt):
            Jp = J[b, p + 1]
            Jdp = Jd[b, p + 1]
            w = quad_w[b, p]
            for a in range(6):
                s1 = 0.0
                s2 = 0.0
                for k in range(nb):
                    s1 += Jp[a, k] * qd[o + k]
                    s2 += Jdp[a, k] * qd[o + k]
                eta[a] = s1
                acc[a] = s2
            # C qd = J^T (Ms Jdot qd - Abar(Ms eta) eta); F_g = J^T Ms [0; R^T g]
            for a in range(6):
                mu[a] = ms[a] * eta[a]
            _abar_mul_into(mu, eta, ab)
            for a in range(6):
                wrench[a] = ms[a] * acc[a] - ab[a]
            R = G[b, p + 1]
            for r in range(3):
                wrench[3 + r] -= ms[3] * (R[0, r] * gravity[0] + R[1, r] * gravity[1]
                                          + R[2, r] * gravity[2])
            for k in range(nb):
                s = 0.0
                for a in range(6):
                    s += Jp[a, k] * wrench[a]
                f[o + k] -= w * s
                for m2 in range(nb):
                    s = 0.0
                    for a in range(6):
                        s += Jp[a, k] * ms[a] * Jp[a, m2]
                    M[o + k, o + m2] += w * s
    return M, f


@njit(cache=True)
def accelerations(pk, G, J, Jd, constraints, q, qd, theta, tau, baumgarte_time):
    """qddot, lambda and M(theta) at the state whose kinematics (G, J, Jd) and constraint terms
    (A, Adot qd, e) are given, under the generalized force tau: M qdd = f + tau + A^T lambda
    with the Baumgarte closure (linalg.kkt_accelerations)."""
    M, f = inertial_terms(pk, G, J, Jd, q, qd, theta)
    A, Adot_qd, e = constraints
    qdd, lam = kkt_accelerations(M, f + tau, A, Adot_qd, e, qd, baumgarte_time)
    return qdd, lam, M
