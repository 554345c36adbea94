"""The plant's integrators compiled, by code: the single-stage steps (explicit Euler, the
paper's, and semi-implicit Euler) and classical RK4 stage by stage, which ccr_model.plant's
integrate (any acceleration function) and fast.plant.plant_step (the packed chain) both run."""

from __future__ import annotations

from numba import njit

#: codes of the integrators (ccr_model.plant.INTEGRATORS, in this order)
EULER, SEMI_IMPLICIT, RK4 = 0, 1, 2
INTEGRATOR_CODES = {"euler": EULER, "semi_implicit": SEMI_IMPLICIT, "rk4": RK4}


@njit(cache=True)
def step_state(integrator, q, qd, qdd, h):
    """One single-stage step: explicit Euler y_{k+1} = y_k + h f(y_k) (the paper's), or
    semi-implicit (velocity first, then the position with the new velocity)."""
    qd_new = qd + h * qdd
    if integrator == EULER:
        return q + h * qd, qd_new
    return q + h * qd_new, qd_new


@njit(cache=True)
def rk4_slope(q, qd, V, Acc, stage, v, a, h):
    """Classical RK4 from (q, qd) over h, one stage at a time: records the slope (v, a) =
    (qdot, qddot) of stage ``stage`` (0 at (q, qd) itself, then 1, 2, 3) in row ``stage`` of V
    and Acc (4 x n each) and returns the state at which the next stage takes its slope (half a
    step along this one for stages 0 and 1, a whole step for stage 2), or after stage 3 the
    step's result, the slopes weighted 1, 2, 2, 1 over 6.

    A caller evaluates each stage's acceleration at the state the previous call returned:
    ``x = (q, qd); for stage in range(4): x = rk4_slope(q, qd, V, Acc, stage, x[1], f(*x), h)``.
    """
    V[stage] = v
    Acc[stage] = a
    if stage == 3:
        return (q + h / 6.0 * (V[0] + 2.0 * V[1] + 2.0 * V[2] + V[3]),
                qd + h / 6.0 * (Acc[0] + 2.0 * Acc[1] + 2.0 * Acc[2] + Acc[3]))
    c = h if stage == 2 else 0.5 * h
    return q + c * v, qd + c * a
