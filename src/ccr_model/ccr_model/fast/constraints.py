"""The loop-closing joints compiled: a joint's pose error and the packed chain's A, Adot qdot
and e."""

from __future__ import annotations

import numpy as np
from numba import njit

from .se3 import inv_mul, log_se3, mm


@njit(cache=True)
def joint_error(g_a, g_off, g_b):
    """e = log(g_b^-1 g_a g_off)."""
    return log_se3(inv_mul(g_b, mm(g_a, g_off)))


@njit(cache=True)
def constraint_terms(pk, G, J, Jd, qd):
    """A, Adot qd and e of the loop-closing joints (ccr_model.constraints.constraints)."""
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
