"""Compiled kernels (numba) for the hot path: body kinematics and the per-body dynamic terms.

Each kernel computes exactly what its plain-numpy counterpart in kinematics.py / chain.py computes
(that implementation is the test oracle); only the loops are compiled. Compilation is cached on
disk, so the first import in a fresh environment pays it once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .se3 import SERIES_SWITCH

_MAGNUS = np.sqrt(3.0) / 12.0
_SW = SERIES_SWITCH


@njit(cache=True)
def _hat3_into(w, out, r0, c0):
    out[r0, c0 + 1] = -w[2]
    out[r0, c0 + 2] = w[1]
    out[r0 + 1, c0] = w[2]
    out[r0 + 1, c0 + 2] = -w[0]
    out[r0 + 2, c0] = -w[1]
    out[r0 + 2, c0 + 1] = w[0]


@njit(cache=True)
def ad(xi):
    out = np.zeros((6, 6))
    _hat3_into(xi[:3], out, 0, 0)
    _hat3_into(xi[:3], out, 3, 3)
    _hat3_into(xi[3:], out, 3, 0)
    return out


@njit(cache=True)
def mm(a, b):
    n, k = a.shape
    m = b.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for p in range(k):
            aip = a[i, p]
            if aip != 0.0:
                for j in range(m):
                    out[i, j] += aip * b[p, j]
    return out


@njit(cache=True)
def mv(a, x):
    n, k = a.shape
    out = np.zeros(n)
    for i in range(n):
        s = 0.0
        for p in range(k):
            s += a[i, p] * x[p]
        out[i] = s
    return out


@njit(cache=True)
def exp_se3(xi):
    w = xi[:3]
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    theta = np.sqrt(t2)
    if theta < _SW:
        a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0)))
        b = 0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0))))
        c = (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0)))) / 6.0
    else:
        s = np.sin(theta)
        a = s / theta
        b = (1.0 - np.cos(theta)) / t2
        c = (theta - s) / (t2 * theta)
    W = np.zeros((3, 3))
    _hat3_into(w, W, 0, 0)
    W2 = mm(W, W)
    g = np.eye(4)
    v = xi[3:]
    for i in range(3):
        for j in range(3):
            g[i, j] += a * W[i, j] + b * W2[i, j]
        g[i, 3] = v[i]
        for j in range(3):
            g[i, 3] += (b * W[i, j] + c * W2[i, j]) * v[j]
    return g


@njit(cache=True)
def Ad_inv(g):
    out = np.zeros((6, 6))
    P = np.zeros((3, 3))
    _hat3_into(g[:3, 3], P, 0, 0)
    for i in range(3):
        for j in range(3):
            rt = g[j, i]
            out[i, j] = rt
            out[3 + i, 3 + j] = rt
            s = 0.0
            for k in range(3):
                s += g[k, i] * P[k, j]
            out[3 + i, j] = -s
    return out


@njit(cache=True)
def tangent_coefficients(theta):
    c = np.empty(4)
    d = np.empty(4)
    if theta < _SW:
        t2 = theta * theta
        t4 = t2 * t2
        t6 = t4 * t2
        t8 = t4 * t4
        c[0] = -0.5 + t4 / 720.0 - t6 / 20160.0 + t8 / 1209600.0
        c[1] = 1.0 / 6.0 - t4 / 5040.0 + t6 / 181440.0 - t8 / 13305600.0
        c[2] = -1.0 / 24.0 + t2 / 360.0 - t4 / 13440.0 + t6 / 907200.0 - t8 / 95800320.0
        c[3] = (1.0 / 120.0 - t2 / 2520.0 + t4 / 120960.0 - t6 / 9979200.0
                + t8 / 1245404160.0)
        d[0] = t2 / 180.0 - t4 / 3360.0 + t6 / 151200.0 - t8 / 11975040.0
        d[1] = -t2 / 1260.0 + t4 / 30240.0 - t6 / 1663200.0 + t8 / 155675520.0
        d[2] = 1.0 / 180.0 - t2 / 3360.0 + t4 / 151200.0 - t6 / 11975040.0 + t8 / 1452971520.0
        d[3] = (-1.0 / 1260.0 + t2 / 30240.0 - t4 / 1663200.0 + t6 / 155675520.0
                - t8 / 21794572800.0)
    else:
        t = theta
        s = np.sin(t)
        co = np.cos(t)
        c[0] = (t * s + 4.0 * co - 4.0) / (2.0 * t**2)
        c[1] = (t * (co + 4.0) - 5.0 * s) / (2.0 * t**3)
        c[2] = (0.5 * t * s + co - 1.0) / t**4
        c[3] = (t * (co + 2.0) - 3.0 * s) / (2.0 * t**5)
        n1 = t * t * co - 5.0 * t * s - 8.0 * co + 8.0
        n2 = -t * t * s - 7.0 * t * co - 8.0 * t + 15.0 * s
        d[0] = n1 / (2.0 * t**4)
        d[1] = n2 / (2.0 * t**5)
        d[2] = n1 / (2.0 * t**6)
        d[3] = n2 / (2.0 * t**7)
    return c, d


@njit(cache=True)
def tangent_and_rate(Om, Omd):
    theta = np.sqrt(Om[0] ** 2 + Om[1] ** 2 + Om[2] ** 2)
    c, d = tangent_coefficients(theta)
    wdw = Om[0] * Omd[0] + Om[1] * Omd[1] + Om[2] * Omd[2]
    a1 = ad(Om)
    b1 = ad(Omd)
    a2 = mm(a1, a1)
    a3 = mm(a2, a1)
    a4 = mm(a3, a1)
    da2 = mm(b1, a1) + mm(a1, b1)
    da3 = mm(da2, a1) + mm(a2, b1)
    da4 = mm(da3, a1) + mm(a3, b1)
    T = np.eye(6) + c[0] * a1 + c[1] * a2 + c[2] * a3 + c[3] * a4
    Td = (wdw * (d[0] * a1 + d[1] * a2 + d[2] * a3 + d[3] * a4)
          + c[0] * b1 + c[1] * da2 + c[2] * da3 + c[3] * da4)
    return T, Td


@njit(cache=True)
def step(g, J, Jd, h, phi1, phi2, q_s, qd_s, n_base):
    """One Magnus step of g, J, Jdot (kinematics._step)."""
    xi1 = mv(phi1, q_s)
    xi2 = mv(phi2, q_s)
    xi1[3] += 1.0
    xi2[3] += 1.0
    A1 = ad(xi1)
    A2 = ad(xi2)
    c = _MAGNUS * h * h
    Om = 0.5 * h * (xi1 + xi2) + c * mv(A1, xi2)
    S = 0.5 * h * (phi1 + phi2) + c * (mm(A1, phi2) - mm(A2, phi1))
    Sd = c * (mm(ad(mv(phi1, qd_s)), phi2) - mm(ad(mv(phi2, qd_s)), phi1))
    Omd = mv(S, qd_s)
    T, Td = tangent_and_rate(Om, Omd)
    E = exp_se3(Om)
    AdEi = Ad_inv(E)
    J_moved = mm(AdEi, J)
    TS = mm(T, S)
    J_new = J_moved.copy()
    ns = S.shape[1]
    for i in range(6):
        for j in range(ns):
            J_new[i, n_base + j] += TS[i, j]
    Jd_new = mm(AdEi, Jd) - mm(ad(mv(T, Omd)), J_moved)
    TdS = mm(Td, S) + mm(T, Sd)
    for i in range(6):
        for j in range(ns):
            Jd_new[i, n_base + j] += TdS[i, j]
    return mm(g, E), J_new, Jd_new


@njit(cache=True)
def body_kinematics(free, base_pose, phi_z, steps, q, qd):
    """g, J, Jdot at the nodes [base, quadrature points, tip] (kinematics.body_kinematics)."""
    n_base = 6 if free else 0
    nb = q.shape[0]
    nn = steps.shape[0] + 1
    G = np.zeros((nn, 4, 4))
    Js = np.zeros((nn, 6, nb))
    Jds = np.zeros((nn, 6, nb))
    J = np.zeros((6, nb))
    Jd = np.zeros((6, nb))
    if free:
        T, Td = tangent_and_rate(q[:6].copy(), qd[:6].copy())
        g = mm(base_pose, exp_se3(q[:6].copy()))
        for i in range(6):
            for j in range(6):
                J[i, j] = T[i, j]
                Jd[i, j] = Td[i, j]
    else:
        g = base_pose.copy()
    G[0] = g
    Js[0] = J
    Jds[0] = Jd
    q_s = q[n_base:].copy()
    qd_s = qd[n_base:].copy()
    for k in range(steps.shape[0]):
        g, J, Jd = step(g, J, Jd, steps[k], phi_z[k, 0], phi_z[k, 1], q_s, qd_s, n_base)
        G[k + 1] = g
        Js[k + 1] = J
        Jds[k + 1] = Jd
    return G, Js, Jds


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
def _abar_mul(mu, x):
    """Abar(mu) x = [mu_w x x_w + mu_v x x_v; mu_v x x_w]."""
    out = np.empty(6)
    out[0] = mu[1] * x[2] - mu[2] * x[1] + mu[4] * x[5] - mu[5] * x[4]
    out[1] = mu[2] * x[0] - mu[0] * x[2] + mu[5] * x[3] - mu[3] * x[5]
    out[2] = mu[0] * x[1] - mu[1] * x[0] + mu[3] * x[4] - mu[4] * x[3]
    out[3] = mu[4] * x[2] - mu[5] * x[1]
    out[4] = mu[5] * x[0] - mu[3] * x[2]
    out[5] = mu[3] * x[1] - mu[4] * x[0]
    return out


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
    """Y of one body (nb x 4): columns for rho Jx, rho Jy, rho Jz, rho A."""
    N, _, nb = J.shape
    Y = np.zeros((nb, 4))
    Z = np.zeros((6, 4))
    for i in range(N):
        eta = mv(J[i], qd)
        beta = mv(J[i], qdr)
        alpha = mv(J[i], qddr) + mv(Jd[i], qdr)
        for r in range(3):
            alpha[3 + r] -= (R[i, 0, r] * gravity[0] + R[i, 1, r] * gravity[1]
                             + R[i, 2, r] * gravity[2])
        Z[:] = 0.0
        for p in range(4):
            mu = np.zeros(6)
            if p < 3:
                mu[p] = eta[p]
                Z[p, p] = alpha[p]
            else:
                for r in range(3, 6):
                    mu[r] = eta[r]
                    Z[r, p] = alpha[r]
            ab = _abar_mul(mu, beta)
            for a in range(6):
                Z[a, p] -= ab[a]
        for k in range(nb):
            for a in range(6):
                jk = w[i] * J[i, a, k]
                if jk != 0.0:
                    for p in range(4):
                        Y[k, p] += jk * Z[a, p]
    return Y


@njit(cache=True)
def log_se3(g):
    """se3.log_se3 (principal branch), compiled."""
    R = g[:3, :3]
    cos_t = min(1.0, max(-1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5))
    theta = np.arccos(cos_t)
    sk = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-4:
        w = 0.5 * (1.0 + theta * theta / 6.0) * sk
    elif np.pi - theta < 1e-4:
        k = 0
        best = -1.0
        for i in range(3):
            bi = 0.5 * (R[i, i] + 1.0)
            if bi > best:
                best = bi
                k = i
        axis = np.empty(3)
        for i in range(3):
            axis[i] = 0.5 * (R[i, k] + (1.0 if i == k else 0.0))
        axis /= np.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
        if sk[0] * axis[0] + sk[1] * axis[1] + sk[2] * axis[2] < 0.0:
            axis = -axis
        w = theta * axis
    else:
        w = theta / (2.0 * np.sin(theta)) * sk
    W = np.zeros((3, 3))
    _hat3_into(w, W, 0, 0)
    if theta < _SW:
        t2 = theta * theta
        d = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0 + t2**3 / 1209600.0
    else:
        d = (1.0 - 0.5 * theta / np.tan(0.5 * theta)) / theta**2
    W2 = mm(W, W)
    out = np.empty(6)
    out[:3] = w
    for i in range(3):
        s = g[i, 3]
        for j in range(3):
            s += (-0.5 * W[i, j] + d * W2[i, j]) * g[j, 3]
        out[3 + i] = s
    return out


@njit(cache=True)
def inv_mul(a, b):
    """a^-1 b for rigid transforms."""
    out = np.eye(4)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += a[k, i] * b[k, j]
            out[i, j] = s
        s = 0.0
        for k in range(3):
            s += a[k, i] * (b[k, 3] - a[k, 3])
        out[i, 3] = s
    return out


@njit(cache=True)
def joint_error(g_a, g_off, g_b):
    """e = log(g_b^-1 g_a g_off)."""
    return log_se3(inv_mul(g_b, mm(g_a, g_off)))


@njit(cache=True)
def tendon_length_change(phi_quad, w, q_s, r):
    """S = -int (|v + k x r| - 1) dX and dS/dq_strain of one straight-routed tendon."""
    N, _, ns = phi_quad.shape
    S = 0.0
    grad = np.zeros(ns)
    for i in range(N):
        xi = mv(phi_quad[i], q_s)
        xi[3] += 1.0
        p0 = xi[3] + xi[1] * r[2] - xi[2] * r[1]
        p1 = xi[4] + xi[2] * r[0] - xi[0] * r[2]
        p2 = xi[5] + xi[0] * r[1] - xi[1] * r[0]
        length = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        t0, t1, t2 = p0 / length, p1 / length, p2 / length
        S -= w[i] * (length - 1.0)
        wr = np.array([r[1] * t2 - r[2] * t1, r[2] * t0 - r[0] * t2, r[0] * t1 - r[1] * t0,
                       t0, t1, t2])
        for k in range(ns):
            s = 0.0
            for a in range(6):
                s += wr[a] * phi_quad[i, a, k]
            grad[k] -= w[i] * s
    return S, grad
