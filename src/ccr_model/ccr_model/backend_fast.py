"""The compiled backend of ClosedChain: backend_reference's functions on fast.py's kernels.

Importing it needs numba (fast.py).
"""

from __future__ import annotations

import numpy as np

from . import fast
from .body import Body
from .kinematics import BodyKinematics

NAME = "fast"

_c = np.ascontiguousarray


def body_kinematics(body: Body, q: np.ndarray, qd: np.ndarray) -> BodyKinematics:
    """g, J, Jdot at the body's nodes (fast.body_kinematics)."""
    qb, qdb = _c(q), _c(qd)
    G, J, Jd = fast.body_kinematics(body.free_base, body.base_pose, body.phi_zanna, body.steps,
                                    qb, qdb)
    return BodyKinematics(body, qb, qdb, G, J, Jd)


# The kernels themselves: numba accepts any layout, and every array ClosedChain passes is
# contiguous already (slices of q, the body kinematics' arrays, the frozen body and joint data).
body_mass = fast.body_mass
body_coriolis = fast.body_coriolis
body_gravity = fast.body_gravity
body_regressor = fast.body_regressor
joint_error = fast.joint_error
tendon_length_change = fast.tendon_length_change
