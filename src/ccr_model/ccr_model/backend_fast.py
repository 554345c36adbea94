"""The compiled backend of ClosedChain: backend_reference's functions on the kernels of
ccr_model.fast (kinematics, dynamics, constraints, tendons).
"""

from __future__ import annotations

import numpy as np

from .body import Body
from .fast import constraints, dynamics, kinematics, tendons
from .kinematics import BodyKinematics

NAME = "fast"

_c = np.ascontiguousarray


def body_kinematics(body: Body, q: np.ndarray, qd: np.ndarray) -> BodyKinematics:
    """g, J, Jdot at the body's nodes (fast.kinematics.body_kinematics)."""
    qb, qdb = _c(q), _c(qd)
    G, J, Jd = kinematics.body_kinematics(body.free_base, body.base_pose, body.phi_zanna,
                                          body.steps, qb, qdb)
    return BodyKinematics(body, qb, qdb, G, J, Jd)


# The kernels themselves: numba accepts any layout, and every array the algorithms pass is
# contiguous already (slices of q, the body kinematics' arrays, the frozen body and joint data).
body_mass = dynamics.body_mass
body_coriolis = dynamics.body_coriolis
body_gravity = dynamics.body_gravity
body_regressor = dynamics.body_regressor
joint_error = constraints.joint_error
tendon_length_change = tendons.tendon_length_change
