"""The linear algebra of the model and the law, compiled: Cholesky over a matrix's envelope,
forward and back substitution, the Gram product, the projector onto the null space of A with
its rank test, and the two KKT solves of the constrained dynamics."""

from __future__ import annotations

import numpy as np
from numba import njit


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
def kkt_accelerations(M, f, A, Adot_qd, e, qd, baumgarte_time):
    """qdd and lambda of M qdd = f + A^T lambda with A qdd + Adot qd + 2/T A qd + e/T^2 = 0.

    The one KKT solve of the model (both dynamics.accelerations call it): lambda from the Schur
    complement (A M^-1 A^T) lambda = gamma - A M^-1 f. With M = L L^T, y = L^-1 f and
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
    # LU: the Schur complement is poorly conditioned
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
def projector(A, rcond):
    """P = I - A^+ A with A^+ = A^T (A A^T)^-1 (eq. 20), and whether A has full row rank.

    The rank test is on the Cholesky factor L of A A^T: a failed factorization, or a pivot
    L_ii below rcond times the largest, means A lost row rank and P is undefined.
    """
    n = A.shape[1]
    nc = A.shape[0]
    P = np.eye(n)
    if nc == 0:
        return P, True
    L, ok = cholesky_factor(A @ A.T)
    if not ok:
        return P, False
    piv = np.diag(L)
    if piv.min() <= rcond * piv.max():
        return P, False
    # A^T (A A^T)^-1 A = Z^T Z with Z = L^-1 A: one forward substitution, a symmetric product
    P -= gram(forward_substitution(L, A))
    return P, True
