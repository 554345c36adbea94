"""Compiled kernels (numba) for the hot path: SE(3), a body's Magnus kinematics, the per-body
dynamic terms and regressor, their assembly over a packed chain (ClosedChain.pack()), the tendon
and constraint terms, and the Cholesky and KKT solves with the plant's step.

The kinematics and the terms compute exactly what their plain-numpy counterparts compute (se3.py,
kinematics.py, backend_reference.py; state.py for the chain's terms), which stay the test oracle;
only the loops are compiled. The KKT solve and the step exist only here (plant.py calls them).
Compilation is cached on disk (`make setup` fills the cache), so no node compiles at run time.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .se3 import NEAR_PI, SERIES_SWITCH

_MAGNUS = np.sqrt(3.0) / 12.0
_SW = SERIES_SWITCH


class PackedChain(NamedTuple):
    """A chain's data as padded arrays for the compiled kernels (ClosedChain.pack)."""

    free: np.ndarray  # 1 where a body has a free 6-DOF base
    base_pose: np.ndarray  # (nb, 4, 4) fixed base poses
    phi_z: np.ndarray  # (nb, steps, 2, 6, ns) strain basis at the Zanna points
    steps: np.ndarray  # (nb, steps) Magnus step lengths
    nsteps: np.ndarray  # steps per body
    ns: np.ndarray  # strain coordinates per body
    nbase: np.ndarray  # base coordinates per body (0 or 6)
    offset: np.ndarray  # first coordinate of each body in q
    ndof: np.ndarray  # coordinates per body
    quad_w: np.ndarray  # (nb, nq) quadrature weights
    nq: np.ndarray  # quadrature points per body
    phi_quad: np.ndarray  # (nb, nq, 6, ns) strain basis at the quadrature points
    ja_body: np.ndarray  # joint side a: body
    ja_node: np.ndarray  # joint side a: node
    jb_body: np.ndarray  # joint side b: body (-1: the world)
    jb_node: np.ndarray  # joint side b: node
    j_adinv: np.ndarray  # (nj, 6, 6) Ad of the inverse joint offset
    j_off: np.ndarray  # (nj, 4, 4) joint offsets
    j_world: np.ndarray  # (nj, 4, 4) world poses of world joints
    t_body: np.ndarray  # actuated tendons: body
    t_r: np.ndarray  # actuated tendons: (y, z) offset as a 3-vector
    t_paired: np.ndarray  # 1 for a tendon pair
    K: np.ndarray  # (n, n) stiffness
    D: np.ndarray  # (n, n) damping
    gravity: np.ndarray  # (3,) gravity, world axes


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
    alpha = J qddr + Jdot qdr - [0; R^T g], beta = J qdr (chain.regressor).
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
    """Y (n x 4 nbod) from padded kinematics (chain.regressor)."""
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
def joint_error(g_a, g_off, g_b):
    """e = log(g_b^-1 g_a g_off)."""
    return log_se3(inv_mul(g_b, mm(g_a, g_off)))


@njit(cache=True)
def tendon_length_change(phi_quad, w, q_s, r):
    """S = -int (|v + k x r| - 1) dX and dS/dq_strain of one straight-routed tendon."""
    grad = np.zeros(q_s.shape[0])
    S = _tendon_length_change_into(phi_quad, w, phi_quad.shape[0], q_s, r, grad)
    return S, grad


@njit(cache=True)
def _tendon_length_change_into(phi_quad, w, nq, q_s, r, grad):
    """tendon_length_change over the first nq points, its gradient added into grad (len(q_s)
    columns of phi_quad are read, so phi_quad may be padded)."""
    ns = q_s.shape[0]
    S = 0.0
    xi = np.empty(6)
    for i in range(nq):
        for a in range(6):
            acc = 0.0
            for k in range(ns):
                acc += phi_quad[i, a, k] * q_s[k]
            xi[a] = acc
        xi[3] += 1.0
        p0 = xi[3] + xi[1] * r[2] - xi[2] * r[1]
        p1 = xi[4] + xi[2] * r[0] - xi[0] * r[2]
        p2 = xi[5] + xi[0] * r[1] - xi[1] * r[0]
        length = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        t0, t1, t2 = p0 / length, p1 / length, p2 / length
        S -= w[i] * (length - 1.0)
        wr0, wr1, wr2 = r[1] * t2 - r[2] * t1, r[2] * t0 - r[0] * t2, r[0] * t1 - r[1] * t0
        for k in range(ns):
            grad[k] -= w[i] * (wr0 * phi_quad[i, 0, k] + wr1 * phi_quad[i, 1, k]
                               + wr2 * phi_quad[i, 2, k] + t0 * phi_quad[i, 3, k]
                               + t1 * phi_quad[i, 4, k] + t2 * phi_quad[i, 5, k])
    return S


# --------------------------------------------------------------------------- allocation-free step
# The hot loop of everything: one Magnus step with every buffer allocated once per body call.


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
def _ad_cols(xi, X, out, m):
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
    """Entry (i, j) of the blocks A, B, Ad, Bd of _tangent_blocks, from the components of w,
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
def _tangent_blocks(Om, Omd, c, d, Tb):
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
def _tangent_apply(A, B, X, m, out):
    """out[:, :m] = [[A, 0], [B, A]] X[:, :m] (a tangent operator or its rate, in blocks)."""
    for k in range(m):
        a0, a1, a2 = X[0, k], X[1, k], X[2, k]
        b0, b1, b2 = X[3, k], X[4, k], X[5, k]
        for i in range(3):
            out[i, k] = A[i, 0] * a0 + A[i, 1] * a1 + A[i, 2] * a2
            out[3 + i, k] = (B[i, 0] * a0 + B[i, 1] * a1 + B[i, 2] * a2
                             + A[i, 0] * b0 + A[i, 1] * b1 + A[i, 2] * b2)


@njit(cache=True)
def _exp_into(xi, E):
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
def _adinv_cols(E, X, out, m):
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


@njit(cache=True)
def _kinematics_buffers(width, nb_max):
    """Scratch arrays of _body_kinematics_into, allocated once per chain evaluation."""
    return (np.empty(4), np.empty(4), np.empty((4, 3, 3)), np.empty((4, 4)), np.empty(6),
            np.empty(6), np.empty(6), np.empty(6), np.empty((6, width)), np.empty((6, width)),
            np.empty((6, width)), np.empty((6, width)), np.empty((6, width)),
            np.empty((6, nb_max)))


@njit(cache=True)
def body_kinematics(free, base_pose, phi_z, steps, q, qd):
    """g, J, Jdot at the nodes [base, quadrature points, tip] (kinematics.body_kinematics)."""
    n_base = 6 if free else 0
    nb = q.shape[0]
    ns = nb - n_base
    nn = steps.shape[0] + 1
    G = np.zeros((nn, 4, 4))
    Js = np.zeros((nn, 6, nb))
    Jds = np.zeros((nn, 6, nb))
    buffers = _kinematics_buffers(max(ns + 1, 6), nb)
    _body_kinematics_into(free, base_pose, phi_z, steps, steps.shape[0], ns, q, qd, G, Js, Jds,
                          buffers)
    return G, Js, Jds


@njit(cache=True)
def _body_kinematics_into(free, base_pose, phi_z, steps, nsteps, ns, q, qd, G, Js, Jds,
                          buffers):
    """body_kinematics written into G, Js, Jds (which may be padded: only the first nsteps + 1
    nodes and nb = len(q) columns are touched; phi_z may be padded past ns columns)."""
    n_base = 6 if free else 0
    nb = q.shape[0]
    c, d, Tb, E, xi1, xi2, Om, Omd, S, TS, TdS, X2, TX2, adz = buffers
    q_s = q[n_base:]
    qd_s = qd[n_base:]
    if free:
        for i in range(6):
            Om[i] = q[i]
            Omd[i] = qd[i]
        _tangent_blocks(Om, Omd, c, d, Tb)
        _exp_into(Om, E)
        for i in range(4):
            for j in range(4):
                s = 0.0
                for k in range(4):
                    s += base_pose[i, k] * E[k, j]
                G[0, i, j] = s
        for i in range(3):
            for j in range(3):
                Js[0, i, j] = Tb[0, i, j]
                Js[0, 3 + i, j] = Tb[1, i, j]
                Js[0, 3 + i, 3 + j] = Tb[0, i, j]
                Jds[0, i, j] = Tb[2, i, j]
                Jds[0, 3 + i, j] = Tb[3, i, j]
                Jds[0, 3 + i, 3 + j] = Tb[2, i, j]
                Js[0, i, 3 + j] = 0.0
                Jds[0, i, 3 + j] = 0.0
    else:
        for i in range(4):
            for j in range(4):
                G[0, i, j] = base_pose[i, j]
    cm = _MAGNUS
    for kstep in range(nsteps):
        h = steps[kstep]
        phi1 = phi_z[kstep, 0]
        phi2 = phi_z[kstep, 1]
        ch2 = cm * h * h
        # strains at the Zanna points and their rates
        for i in range(6):
            s1 = 0.0
            s2 = 0.0
            for k in range(ns):
                s1 += phi1[i, k] * q_s[k]
                s2 += phi2[i, k] * q_s[k]
            xi1[i] = s1
            xi2[i] = s2
        xi1[3] += 1.0
        xi2[3] += 1.0
        # Omega = h/2 (xi1 + xi2) + c h^2 ad_xi1 xi2
        a0 = xi1[1] * xi2[2] - xi1[2] * xi2[1]
        a1 = xi1[2] * xi2[0] - xi1[0] * xi2[2]
        a2 = xi1[0] * xi2[1] - xi1[1] * xi2[0]
        b0 = xi1[4] * xi2[2] - xi1[5] * xi2[1] + xi1[1] * xi2[5] - xi1[2] * xi2[4]
        b1 = xi1[5] * xi2[0] - xi1[3] * xi2[2] + xi1[2] * xi2[3] - xi1[0] * xi2[5]
        b2 = xi1[3] * xi2[1] - xi1[4] * xi2[0] + xi1[0] * xi2[4] - xi1[1] * xi2[3]
        Om[0] = 0.5 * h * (xi1[0] + xi2[0]) + ch2 * a0
        Om[1] = 0.5 * h * (xi1[1] + xi2[1]) + ch2 * a1
        Om[2] = 0.5 * h * (xi1[2] + xi2[2]) + ch2 * a2
        Om[3] = 0.5 * h * (xi1[3] + xi2[3]) + ch2 * b0
        Om[4] = 0.5 * h * (xi1[4] + xi2[4]) + ch2 * b1
        Om[5] = 0.5 * h * (xi1[5] + xi2[5]) + ch2 * b2
        # S = dOmega/dq and Sd = dS/dt, into S and the first ns columns of X2
        _ad_cols(xi1, phi2, TS, ns)
        _ad_cols(xi2, phi1, TdS, ns)
        for i in range(6):
            for k in range(ns):
                S[i, k] = 0.5 * h * (phi1[i, k] + phi2[i, k]) + ch2 * (TS[i, k] - TdS[i, k])
        for i in range(6):
            s1 = 0.0
            s2 = 0.0
            for k in range(ns):
                s1 += phi1[i, k] * qd_s[k]
                s2 += phi2[i, k] * qd_s[k]
            xi1[i] = s1  # reuse: strain rates at the Zanna points
            xi2[i] = s2
        _ad_cols(xi1, phi2, TS, ns)
        _ad_cols(xi2, phi1, TdS, ns)
        for i in range(6):
            s1 = 0.0
            for k in range(ns):
                X2[i, k] = ch2 * (TS[i, k] - TdS[i, k])
                s1 += S[i, k] * qd_s[k]
            Omd[i] = s1
            X2[i, ns] = s1
        _tangent_blocks(Om, Omd, c, d, Tb)
        _tangent_apply(Tb[0], Tb[1], S, ns, TS)
        _tangent_apply(Tb[2], Tb[3], S, ns, TdS)
        _tangent_apply(Tb[0], Tb[1], X2, ns + 1, TX2)
        _exp_into(Om, E)
        Jk = Js[kstep]
        Jdk = Jds[kstep]
        Jn = Js[kstep + 1]
        Jdn = Jds[kstep + 1]
        _adinv_cols(E, Jk, Jn, nb)
        _adinv_cols(E, Jdk, Jdn, nb)
        # zeta = T Omega_dot is column ns of TX2
        for i in range(6):
            xi1[i] = TX2[i, ns]
        _ad_cols(xi1, Jn, adz, nb)
        for i in range(6):
            for k in range(nb):
                Jdn[i, k] -= adz[i, k]
            for k in range(ns):
                Jn[i, n_base + k] += TS[i, k]
                Jdn[i, n_base + k] += TdS[i, k] + TX2[i, k]
        for i in range(4):
            for j in range(4):
                s = 0.0
                for k in range(4):
                    s += G[kstep, i, k] * E[k, j]
                G[kstep + 1, i, j] = s


# --------------------------------------------------------------------------- fused plant step
# The whole forward dynamics of the closed chain in one compiled call: the chain's data are
# packed once into padded arrays (ClosedChain.packed), so a plant step costs one dispatch.


@njit(cache=True)
def chain_kinematics(pk, q, qd):
    """G, J, Jdot of every body at its nodes, padded to the largest body."""
    free, nsteps, ns, offset, ndof = pk.free, pk.nsteps, pk.ns, pk.offset, pk.ndof
    nbod = free.shape[0]
    nn_max = pk.steps.shape[1] + 1
    nb_max = ndof.max()
    G = np.zeros((nbod, nn_max, 4, 4))
    J = np.zeros((nbod, nn_max, 6, nb_max))
    Jd = np.zeros((nbod, nn_max, 6, nb_max))
    buffers = _kinematics_buffers(max(ns.max() + 1, 6), nb_max)
    for b in range(nbod):
        o, nb = offset[b], ndof[b]
        _body_kinematics_into(free[b] == 1, pk.base_pose[b], pk.phi_z[b], pk.steps[b],
                              nsteps[b], ns[b], q[o:o + nb], qd[o:o + nb], G[b], J[b], Jd[b],
                              buffers)
    return G, J, Jd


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
def tendon_terms(pk, q, side_signs):
    """S (m,) and dS/dq (m, n) of the actuated tendons, each routed at side_signs[t] * r."""
    (free, base_pose, phi_z, steps, nsteps, ns, nbase, offset, ndof, quad_w, nq, phi_quad,
     ja_body, ja_node, jb_body, jb_node, j_adinv, j_off, j_world, t_body, t_r, t_paired,
     K, D, gravity) = pk
    m = t_body.shape[0]
    S = np.zeros(m)
    dS = np.zeros((m, q.shape[0]))
    for t in range(m):
        b = t_body[t]
        o = offset[b] + nbase[b]
        S[t] = _tendon_length_change_into(phi_quad[b], quad_w[b], nq[b], q[o:o + ns[b]],
                                          side_signs[t] * t_r[t], dS[t, o:o + ns[b]])
    return S, dS


@njit(cache=True)
def constraint_terms(pk, G, J, Jd, qd):
    """A, Adot qd and e of the loop-closing joints (ClosedChain.constraints)."""
    (free, base_pose, phi_z, steps, nsteps, ns, nbase, offset, ndof, quad_w, nq, phi_quad,
     ja_body, ja_node, jb_body, jb_node, j_adinv, j_off, j_world, t_body, t_r, t_paired,
     K, D, gravity) = pk
    n = qd.shape[0]
    nj = ja_body.shape[0]
    nc = 6 * nj
    A = np.zeros((nc, n))
    Adot_qd = np.zeros(nc)
    e = np.zeros(nc)
    for j in range(nj):
        ba, na = ja_body[j], ja_node[j]
        oa, nba = offset[ba], ndof[ba]
        Ad = j_adinv[j]
        for r in range(6):
            for k in range(nba):
                s = 0.0
                sd = 0.0
                for a in range(6):
                    s += Ad[r, a] * J[ba, na, a, k]
                    sd += Ad[r, a] * Jd[ba, na, a, k]
                A[6 * j + r, oa + k] = s
                Adot_qd[6 * j + r] += sd * qd[oa + k]
        if jb_body[j] < 0:
            gb = j_world[j].copy()
        else:
            bb, nbn = jb_body[j], jb_node[j]
            ob, nbb = offset[bb], ndof[bb]
            gb = G[bb, nbn].copy()
            for r in range(6):
                for k in range(nbb):
                    A[6 * j + r, ob + k] -= J[bb, nbn, r, k]
                    Adot_qd[6 * j + r] -= Jd[bb, nbn, r, k] * qd[ob + k]
        ej = log_se3(inv_mul(gb, mm(G[ba, na].copy(), j_off[j])))
        for r in range(6):
            e[6 * j + r] = ej[r]
    return A, Adot_qd, e


@njit(cache=True)
def _envelope(M):
    """First column of each row's nonzero band: start[i] = min{j : M[i, j] != 0} (i if none).

    The chain's mass matrix is block diagonal by body, so its Cholesky factor keeps that
    envelope; skipping the zeros outside it changes no rounding (only exact zeros are dropped).
    """
    n = M.shape[0]
    start = np.empty(n, dtype=np.int64)
    for i in range(n):
        j = 0
        while j < i and M[i, j] == 0.0:
            j += 1
        start[i] = j
    return start


@njit(cache=True)
def cholesky_factor(M):
    """Lower-triangular L with L L^T = M, and whether M is positive definite (else L is partial).

    An envelope (skyline) factorization: L[i, k] = 0 left of the first nonzero of row i of M.
    """
    L, _, ok = _cholesky_envelope(M)
    return L, ok


@njit(cache=True)
def _cholesky_envelope(M):
    """cholesky_factor's L and ok, with the envelope it used: for a positive definite M it is L's
    own (row i's first entry is M's divided by a pivot, never zero), so a solve can reuse it."""
    n = M.shape[0]
    L = np.zeros((n, n))
    start = _envelope(M)
    for j in range(n):
        s = M[j, j]
        for k in range(start[j], j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return L, start, False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            if start[i] > j:
                continue
            s = M[i, j]
            for k in range(max(start[i], start[j]), j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return L, start, True


@njit(cache=True)
def cholesky_solve_factored(L, B):
    """(L L^T)^-1 B by forward and back substitution (over L's envelope)."""
    return _solve_envelope(L, _envelope(L), B)


@njit(cache=True)
def forward_substitution(L, B):
    """L^-1 B for a lower-triangular L (over L's envelope)."""
    return _forward_envelope(L, _envelope(L), B)


@njit(cache=True)
def _forward_envelope(L, start, B):
    """L^-1 B by forward substitution over a known envelope ``start`` of L."""
    n = L.shape[0]
    m = B.shape[1]
    X = np.empty((n, m))
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for k in range(start[i], i):
                s -= L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
    return X


@njit(cache=True)
def _backward_envelope_into(L, start, x):
    """x <- L^-T x in place by back substitution over a known envelope ``start`` of L."""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            if start[k] <= i:
                s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@njit(cache=True)
def _solve_envelope(L, start, B):
    """cholesky_solve_factored over a known envelope ``start`` of L."""
    X = _forward_envelope(L, start, B)
    for c in range(X.shape[1]):
        _backward_envelope_into(L, start, X[:, c])
    return X


@njit(cache=True)
def _cholesky_envelope_or_raise(M):
    """_cholesky_envelope's L and envelope; raises LinAlgError for a non-SPD M."""
    L, start, ok = _cholesky_envelope(M)
    if not ok:
        raise np.linalg.LinAlgError("matrix is not positive definite")
    return L, start


@njit(cache=True)
def gram(X):
    """X^T X, symmetric by construction (each entry above the diagonal computed once)."""
    n, m = X.shape
    S = np.empty((m, m))
    for a in range(m):
        for b in range(a, m):
            s = 0.0
            for i in range(n):
                s += X[i, a] * X[i, b]
            S[a, b] = s
            S[b, a] = s
    return S


@njit(cache=True)
def cholesky_solve(M, B):
    """M^-1 B for symmetric positive definite M by Cholesky (raises on a non-SPD M)."""
    L, start = _cholesky_envelope_or_raise(M)
    return _solve_envelope(L, start, B)


@njit(cache=True)
def kkt_accelerations(M, f, A, Adot_qd, e, qd, baumgarte_time):
    """qdd and lambda of M qdd = f + A^T lambda with A qdd + Adot qd + 2/T A qd + e/T^2 = 0.

    The one KKT solve of the package (plant.constrained_accelerations calls it): lambda from the
    Schur complement (A M^-1 A^T) lambda = gamma - A M^-1 f. With M = L L^T, y = L^-1 f and
    Z = L^-1 A^T, the complement is Z^T Z and its right side gamma - Z^T y, so A^T and f need
    forward substitutions only; qdd = L^-T (y + Z lambda) is the one back substitution.
    Without constraints (nc = 0) it is M^-1 f.
    """
    T = baumgarte_time
    n = M.shape[0]
    nc = A.shape[0]
    L, start = _cholesky_envelope_or_raise(M)
    rhs = np.empty((n, nc + 1))
    rhs[:, 0] = f
    for i in range(n):
        for r in range(nc):
            rhs[i, r + 1] = A[r, i]
    W = _forward_envelope(L, start, rhs)
    y = np.ascontiguousarray(W[:, 0])
    if nc == 0:
        _backward_envelope_into(L, start, y)
        return y, np.zeros(0)
    gamma = -Adot_qd - (2.0 / T) * (A @ qd) - e / (T * T)
    Z = W[:, 1:]
    r = np.empty(nc)
    for a in range(nc):
        s = gamma[a]
        for i in range(n):
            s -= Z[i, a] * y[i]
        r[a] = s
    # LU as in plant.constrained_accelerations: the Schur complement is poorly conditioned
    lam = np.linalg.solve(gram(Z), r)
    for i in range(n):
        s = y[i]
        for a in range(nc):
            s += Z[i, a] * lam[a]
        y[i] = s
    _backward_envelope_into(L, start, y)
    return y, lam


@njit(cache=True)
def kkt_accelerations_general(Mp, f, A, Adot_qd, e, qd, baumgarte_time):
    """qdd of Mp qdd = f + A^T lambda under kkt_accelerations' Baumgarte closure, for an Mp that
    need not be symmetric: the linearly implicit step's M - h dF/dqdot, whose damping and
    control parts are not. The whole saddle-point system [Mp A^T; A 0] by LU with partial
    pivoting (n + nc = 28 unknowns on the rig, a few microseconds)."""
    T = baumgarte_time
    n = Mp.shape[0]
    nc = A.shape[0]
    K = np.zeros((n + nc, n + nc))
    rhs = np.empty(n + nc)
    K[:n, :n] = Mp
    K[:n, n:] = A.T
    K[n:, :n] = A
    rhs[:n] = f
    rhs[n:] = -Adot_qd - (2.0 / T) * (A @ qd) - e / (T * T)
    return np.linalg.solve(K, rhs)[:n].copy()


@njit(cache=True)
def pulling_sides(pk, u):
    """+1 where the "+" tendon of a pair pulls, -1 for the antagonist, 0 for a slack lone one."""
    t_paired = pk.t_paired
    sides = np.ones(u.shape[0])
    for t in range(u.shape[0]):
        if u[t] < 0.0:
            sides[t] = -1.0 if t_paired[t] == 1 else 0.0
    return sides


@njit(cache=True)
def tendon_generalized_force(pk, q, u):
    """chain.tendon_force: the pulling side of each pair acts with |u|."""
    sides = pulling_sides(pk, u)
    _, dS = tendon_terms(pk, q, sides)
    tau = np.zeros(q.shape[0])
    for t in range(u.shape[0]):
        if sides[t] != 0.0:
            tau += abs(u[t]) * dS[t]
    return tau


@njit(cache=True)
def plant_accelerations(pk, q, qd, theta, u, baumgarte_time):
    """qdd, lambda and e of the closed chain under pair tensions u (Plant.accelerations)."""
    G, J, Jd = chain_kinematics(pk, q, qd)
    M, f = inertial_terms(pk, G, J, Jd, q, qd, theta)
    f += tendon_generalized_force(pk, q, u)
    A, Adot_qd, e = constraint_terms(pk, G, J, Jd, qd)
    qdd, lam = kkt_accelerations(M, f, A, Adot_qd, e, qd, baumgarte_time)
    return qdd, lam, e


#: single-stage integrators of step_state (plant.INTEGRATORS' first two)
EULER, SEMI_IMPLICIT = 0, 1


@njit(cache=True)
def step_state(integrator, q, qd, qdd, h):
    """One single-stage step: explicit Euler y_{k+1} = y_k + h f(y_k) (the paper's), or
    semi-implicit (velocity first, then the position with the new velocity)."""
    qd_new = qd + h * qdd
    if integrator == EULER:
        return q + h * qd, qd_new
    return q + h * qd_new, qd_new
