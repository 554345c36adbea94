"""A chain's data as the padded arrays the compiled kernels read (ClosedChain.pack())."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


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
