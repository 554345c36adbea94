"""A run of plant steps under one held command, in one compiled call (the simulator's run and the
offline rig loop's plant, ccr_controller/simulation.py).

ccr_sim's Simulation.run steps the plant in Python, one Plant.step per step. In displacement mode
(the rig's graph: the servos hold tendon displacements) every step also evaluates the servo
tension
u = clip(k (S_cmd - (S(q) - S_rest)) - c Sdot, -bound, bound) (ccr_model.tendon_servo) through
ccr_model's Python ChainState, which costs several times the compiled plant step itself: at the
rig's 3.5e-4 s step the sim then needed more than one core for real time on a 2-core machine.
Here the whole run, servo tension included, stays in ccr_model.fast's packed kernels, which
only read S and dS/dq from the strains. The chain must be one the packed plant step models
(``supported``) and the integrator single-stage; otherwise Simulation.run keeps the Python loop,
which stays the reference (a test keeps both equal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .chain import ClosedChain
from .fast.integrators import step_state
from .fast.plant import plant_accelerations
from .fast.tendons import tendon_terms
from .plant import SINGLE_STAGE
from .servo_motion import follow


def supported(chain: ClosedChain, integrator: str) -> bool:
    """The packed plant step (fast backend, loops closed by joints) and a single-stage step."""
    return chain.backend == "fast" and chain.n_c > 0 and integrator in SINGLE_STAGE


@njit(cache=True)
def servo_tension(pk, q, qd, S_cmd, S_rest, stiffness, damping, bound):
    """TendonServo.tension at (q, qd): both sides of each pair routed at +r, as S(q) is."""
    S, dS = tendon_terms(pk, q, np.ones(S_cmd.shape[0]))
    u = stiffness * (S_cmd - (S - S_rest)) - damping * (dS @ qd)
    return np.minimum(np.maximum(u, -bound), bound)


@njit(cache=True)
def run_steps(pk, q, qd, theta, baumgarte_time, integrator, dt, n, servo, u_held, S_cmd,
              S_rest, stiffness, damping, bound, moving, S_goal, time_constant, max_speed):
    """n plant steps from (q, qd); tensions u_held, or (servo) the servo law at every step,
    against the servo positions S_cmd; with ``moving`` those follow S_goal after every step
    (servo_motion.follow, time_constant, max_speed).

    Returns (q, qd, S_cmd); the run stops at the first non-finite state (the caller checks it).
    """
    u = u_held
    for _ in range(n):
        if servo:
            u = servo_tension(pk, q, qd, S_cmd, S_rest, stiffness, damping, bound)
        qdd = plant_accelerations(pk, q, qd, theta, u, baumgarte_time)[0]
        q, qd = step_state(integrator, q, qd, qdd, dt)
        if moving:
            S_cmd = follow(S_cmd, S_goal, dt, time_constant, max_speed)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            break
    return q, qd, S_cmd
