"""SE(3) for the compiled kinematics: products, the log, exp and Ad^-1 into given buffers, and
the tangent operator T(Omega) with its rate in closed form (ccr_model.se3 is the plain code they
are tested against)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..se3 import NEAR_PI, SERIES_SWITCH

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
def log_se3(g):
    """se3.log_se3 (principal branch), compiled."""
    R = g[:3, :3]
    sk = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    sin_t = 0.5 * np.sqrt(sk[0] ** 2 + sk[1] ** 2 + sk[2] ** 2)
    cos_t = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    theta = np.arctan2(sin_t, cos_t)
    if theta < 1e-4:
        w = 0.5 * (1.0 + theta * theta / 6.0) * sk
    elif theta > NEAR_PI:
        j = 0
        best = -1.0
        for i in range(3):
            if R[i, i] > best:
                best = R[i, i]
                j = i
        kjj = (R[j, j] - cos_t) / (1.0 - cos_t)
        axis = np.empty(3)
        for i in range(3):
            axis[i] = (0.5 * (R[i, j] + R[j, i]) - (cos_t if i == j else 0.0)) / (1.0 - cos_t)
        axis /= np.sqrt(kjj)
        if sk[0] * axis[0] + sk[1] * axis[1] + sk[2] * axis[2] < 0.0:
            axis = -axis
        w = theta * axis
    else:
        w = theta / (2.0 * sin_t) * sk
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
def _coefficients_into(theta, c, d):
    """c_1..c_4 and d_1..d_4 of se3.tangent_coefficients, written into c and d."""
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


@njit(cache=True)
def ad_cols(xi, X, out, m):
    """out[:, :m] = ad_xi X[:, :m]."""
    w0, w1, w2, v0, v1, v2 = xi[0], xi[1], xi[2], xi[3], xi[4], xi[5]
    for k in range(m):
        a0, a1, a2 = X[0, k], X[1, k], X[2, k]
        b0, b1, b2 = X[3, k], X[4, k], X[5, k]
        out[0, k] = w1 * a2 - w2 * a1
        out[1, k] = w2 * a0 - w0 * a2
        out[2, k] = w0 * a1 - w1 * a0
        out[3, k] = v1 * a2 - v2 * a1 + w1 * b2 - w2 * b1
        out[4, k] = v2 * a0 - v0 * a2 + w2 * b0 - w0 * b2
        out[5, k] = v0 * a1 - v1 * a0 + w0 * b1 - w1 * b0


@njit(cache=True, inline="always")
def _tangent_entry(k, dij, Wij, Vij, Wdij, Vdij, wi, wj, vi, vj, ui, uj, ai, aj, bi, bj, udi,
                   udj):
    """Entry (i, j) of the blocks A, B, Ad, Bd of tangent_blocks, from the components of w,
    v, u = w x v, their rates (a, b, ud) at i and j, the entries of the hats of w, v, a, b
    and delta_ij; k holds the scalars the nine entries share."""
    t2, s, sd, wdw, al, be, ald, bed, c3d, c0, c2, c3, d0, d2 = k
    W2 = wi * wj - t2 * dij
    K2 = vi * wj + wi * vj - 2.0 * s * dij
    K3 = ui * wj - wi * uj - 3.0 * s * Wij
    W2d = wi * aj + ai * wj - 2.0 * wdw * dij
    K2d = bi * wj + vi * aj + ai * vj + wi * bj - 2.0 * sd * dij
    K3d = udi * wj + ui * aj - ai * uj - wi * udj - 3.0 * sd * Wij - 3.0 * s * Wdij
    return (dij + al * Wij + be * W2,
            c0 * Vij + be * K2 + c2 * K3 - 2.0 * s * c3 * W2,
            ald * Wij + al * Wdij + bed * W2 + be * W2d,
            (wdw * d0 * Vij + c0 * Vdij + bed * K2 + be * K2d + wdw * d2 * K3 + c2 * K3d
             - 2.0 * (c3d * s * W2 + c3 * sd * W2 + c3 * s * W2d)))


@njit(cache=True)
def tangent_blocks(Om, Omd, c, d, Tb):
    """The 3 x 3 blocks of T(Omega) = [[A, 0], [B, A]] into Tb[0], Tb[1], and of dT/dt =
    [[Ad, 0], [Bd, Ad]] into Tb[2], Tb[3]; c, d (4 each) take _coefficients_into's c_k, d_k.

    T = I + sum_k c_k ad^k (k = 1..4) in closed form: with w^3 = -|w|^2 w (hats), u = w x v and
    s = w . v, A = I + (c1 - t2 c3) w^ + (c2 - t2 c4) w^^2 and
    B = c1 v^ + (c2 - t2 c4) (v w' + w v' - 2 s I) + c3 (u w' - w u' - 3 s w^) - 2 s c4 w^^2;
    the rates by the product rule, with dc_k/dt = (w . w_dot) d_k.

    The nine entries are written out, each with its hat entries as literals: a loop over
    (i, j) that indexed tuples of the components took 2.5x as long (350 against 140 ns).
    """
    w0, w1, w2, v0, v1, v2 = Om[0], Om[1], Om[2], Om[3], Om[4], Om[5]
    a0, a1, a2, b0, b1, b2 = Omd[0], Omd[1], Omd[2], Omd[3], Omd[4], Omd[5]
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    _coefficients_into(np.sqrt(t2), c, d)
    s = w0 * v0 + w1 * v1 + w2 * v2
    wdw = w0 * a0 + w1 * a1 + w2 * a2
    sd = a0 * v0 + a1 * v1 + a2 * v2 + w0 * b0 + w1 * b1 + w2 * b2
    # u = w x v and its rate e
    u0, u1, u2 = w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0
    e0 = a1 * v2 - a2 * v1 + w1 * b2 - w2 * b1
    e1 = a2 * v0 - a0 * v2 + w2 * b0 - w0 * b2
    e2 = a0 * v1 - a1 * v0 + w0 * b1 - w1 * b0
    # t2, s, sd, wdw; alpha = c1 - t2 c3, beta = c2 - t2 c4 and their rates; c4's rate; c, d
    k = (t2, s, sd, wdw, c[0] - t2 * c[2], c[1] - t2 * c[3],
         wdw * (d[0] - 2.0 * c[2] - t2 * d[2]), wdw * (d[1] - 2.0 * c[3] - t2 * d[3]),
         wdw * d[3], c[0], c[2], c[3], d[0], d[2])
    A, B, Ad, Bd = Tb[0], Tb[1], Tb[2], Tb[3]
    # row by row: delta, the hats' entries (w^, v^, a^, b^), then the i and j components
    A[0, 0], B[0, 0], Ad[0, 0], Bd[0, 0] = _tangent_entry(
        k, 1.0, 0.0, 0.0, 0.0, 0.0, w0, w0, v0, v0, u0, u0, a0, a0, b0, b0, e0, e0)
    A[0, 1], B[0, 1], Ad[0, 1], Bd[0, 1] = _tangent_entry(
        k, 0.0, -w2, -v2, -a2, -b2, w0, w1, v0, v1, u0, u1, a0, a1, b0, b1, e0, e1)
    A[0, 2], B[0, 2], Ad[0, 2], Bd[0, 2] = _tangent_entry(
        k, 0.0, w1, v1, a1, b1, w0, w2, v0, v2, u0, u2, a0, a2, b0, b2, e0, e2)
    A[1, 0], B[1, 0], Ad[1, 0], Bd[1, 0] = _tangent_entry(
        k, 0.0, w2, v2, a2, b2, w1, w0, v1, v0, u1, u0, a1, a0, b1, b0, e1, e0)
    A[1, 1], B[1, 1], Ad[1, 1], Bd[1, 1] = _tangent_entry(
        k, 1.0, 0.0, 0.0, 0.0, 0.0, w1, w1, v1, v1, u1, u1, a1, a1, b1, b1, e1, e1)
    A[1, 2], B[1, 2], Ad[1, 2], Bd[1, 2] = _tangent_entry(
        k, 0.0, -w0, -v0, -a0, -b0, w1, w2, v1, v2, u1, u2, a1, a2, b1, b2, e1, e2)
    A[2, 0], B[2, 0], Ad[2, 0], Bd[2, 0] = _tangent_entry(
        k, 0.0, -w1, -v1, -a1, -b1, w2, w0, v2, v0, u2, u0, a2, a0, b2, b0, e2, e0)
    A[2, 1], B[2, 1], Ad[2, 1], Bd[2, 1] = _tangent_entry(
        k, 0.0, w0, v0, a0, b0, w2, w1, v2, v1, u2, u1, a2, a1, b2, b1, e2, e1)
    A[2, 2], B[2, 2], Ad[2, 2], Bd[2, 2] = _tangent_entry(
        k, 1.0, 0.0, 0.0, 0.0, 0.0, w2, w2, v2, v2, u2, u2, a2, a2, b2, b2, e2, e2)


@njit(cache=True)
def tangent_apply(A, B, X, m, out):
    """out[:, :m] = [[A, 0], [B, A]] X[:, :m] (a tangent operator or its rate, in blocks)."""
    for k in range(m):
        a0, a1, a2 = X[0, k], X[1, k], X[2, k]
        b0, b1, b2 = X[3, k], X[4, k], X[5, k]
        for i in range(3):
            out[i, k] = A[i, 0] * a0 + A[i, 1] * a1 + A[i, 2] * a2
            out[3 + i, k] = (B[i, 0] * a0 + B[i, 1] * a1 + B[i, 2] * a2
                             + A[i, 0] * b0 + A[i, 1] * b1 + A[i, 2] * b2)


@njit(cache=True)
def exp_into(xi, E):
    """E = exp(xi^) without allocation."""
    w0, w1, w2 = xi[0], xi[1], xi[2]
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    theta = np.sqrt(t2)
    if theta < _SW:
        a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0)))
        b = 0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0))))
        cc = (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0)))) / 6.0
    else:
        s = np.sin(theta)
        a = s / theta
        b = (1.0 - np.cos(theta)) / t2
        cc = (theta - s) / (t2 * theta)
    # W^2 = w w^T - |w|^2 I
    W = ((0.0, -w2, w1), (w2, 0.0, -w0), (-w1, w0, 0.0))
    wv = (w0, w1, w2)
    v = (xi[3], xi[4], xi[5])
    for i in range(3):
        for j in range(3):
            W2ij = wv[i] * wv[j] - (t2 if i == j else 0.0)
            E[i, j] = (1.0 if i == j else 0.0) + a * W[i][j] + b * W2ij
        s3 = v[i]
        for j in range(3):
            W2ij = wv[i] * wv[j] - (t2 if i == j else 0.0)
            s3 += (b * W[i][j] + cc * W2ij) * v[j]
        E[i, 3] = s3
        E[3, i] = 0.0
    E[3, 3] = 1.0


@njit(cache=True)
def adinv_cols(E, X, out, m):
    """out[:, :m] = Ad_{E^-1} X[:, :m] = R^T [Xw; Xv - p x Xw]."""
    p0, p1, p2 = E[0, 3], E[1, 3], E[2, 3]
    for k in range(m):
        a0, a1, a2 = X[0, k], X[1, k], X[2, k]
        b0 = X[3, k] - (p1 * a2 - p2 * a1)
        b1 = X[4, k] - (p2 * a0 - p0 * a2)
        b2 = X[5, k] - (p0 * a1 - p1 * a0)
        for i in range(3):
            out[i, k] = E[0, i] * a0 + E[1, i] * a1 + E[2, i] * a2
            out[3 + i, k] = E[0, i] * b0 + E[1, i] * b1 + E[2, i] * b2
