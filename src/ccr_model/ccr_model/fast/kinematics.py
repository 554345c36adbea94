"""A body's Magnus kinematics compiled, allocation-free, and the packed chain's (every body at
its nodes, padded to the largest), with the task point at a node.

The hot loop of everything: one Magnus step with every buffer allocated once per body call
(kinematics.py, the plain code, is what it is tested against).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .se3 import ad_cols, adinv_cols, exp_into, tangent_apply, tangent_blocks

_MAGNUS = np.sqrt(3.0) / 12.0


# a plain call, left to LLVM: inlined by numba itself (inline="always") the whole kinematics
# pass ran about 10 % slower
@njit(cache=True)
def _basis_times(phi1, phi2, x, ns, out1, out2):
    """out1 = phi1 x and out2 = phi2 x over the first ns columns (strains or their rates at the
    two Zanna points of a step)."""
    for i in range(6):
        s1 = 0.0
        s2 = 0.0
        for k in range(ns):
            s1 += phi1[i, k] * x[k]
            s2 += phi2[i, k] * x[k]
        out1[i] = s1
        out2[i] = s2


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
        tangent_blocks(Om, Omd, c, d, Tb)
        exp_into(Om, E)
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
        _basis_times(phi1, phi2, q_s, ns, xi1, xi2)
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
        ad_cols(xi1, phi2, TS, ns)
        ad_cols(xi2, phi1, TdS, ns)
        for i in range(6):
            for k in range(ns):
                S[i, k] = 0.5 * h * (phi1[i, k] + phi2[i, k]) + ch2 * (TS[i, k] - TdS[i, k])
        _basis_times(phi1, phi2, qd_s, ns, xi1, xi2)  # reuse: strain rates at the Zanna points
        ad_cols(xi1, phi2, TS, ns)
        ad_cols(xi2, phi1, TdS, ns)
        for i in range(6):
            s1 = 0.0
            for k in range(ns):
                X2[i, k] = ch2 * (TS[i, k] - TdS[i, k])
                s1 += S[i, k] * qd_s[k]
            Omd[i] = s1
            X2[i, ns] = s1
        tangent_blocks(Om, Omd, c, d, Tb)
        tangent_apply(Tb[0], Tb[1], S, ns, TS)
        tangent_apply(Tb[2], Tb[3], S, ns, TdS)
        tangent_apply(Tb[0], Tb[1], X2, ns + 1, TX2)
        exp_into(Om, E)
        Jk = Js[kstep]
        Jdk = Jds[kstep]
        Jn = Js[kstep + 1]
        Jdn = Jds[kstep + 1]
        adinv_cols(E, Jk, Jn, nb)
        adinv_cols(E, Jdk, Jdn, nb)
        # zeta = T Omega_dot is column ns of TX2
        for i in range(6):
            xi1[i] = TX2[i, ns]
        ad_cols(xi1, Jn, adz, nb)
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
def task_point(pk, G, J, body, node):
    """The point at a body's kinematic node (the task point when it lies on one,
    ccr_model.task.task_node) and its Jacobian R J_v (3 x n) from the packed kinematics."""
    o, nb = pk.offset[body], pk.ndof[body]
    R = np.ascontiguousarray(G[body, node, :3, :3])
    Jt = np.zeros((3, pk.K.shape[0]))
    Jt[:, o:o + nb] = R @ np.ascontiguousarray(J[body, node, 3:, :nb])
    return G[body, node, :3, 3].copy(), Jt
