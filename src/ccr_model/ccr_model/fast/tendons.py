"""The tendons compiled: a straight-routed tendon's length change and its gradient, the packed
chain's S and dS/dq, and the generalized force of signed pair tensions."""

from __future__ import annotations

import numpy as np
from numba import njit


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
    """ccr_model.tendons.tendon_force: the pulling side of each pair acts with |u|."""
    sides = pulling_sides(pk, u)
    _, dS = tendon_terms(pk, q, sides)
    tau = np.zeros(q.shape[0])
    for t in range(u.shape[0]):
        if sides[t] != 0.0:
            tau += abs(u[t]) * dS[t]
    return tau
