"""How a position-controlled servo follows its goal: a first-order lag whose speed is capped.

The AX-12A's position loop, as the bus emulator models it (ccr_dynamixel_driver's emulator:
time constant 0.03 s; speed capped by Moving Speed, 0.111 rpm per unit, so the driver's
moving_speed 300 is 33.3 rpm, 3.487 rad/s of the shaft), is

    dx/dt = clip((goal - x) / time_constant, -max_speed, max_speed).

For a goal held over an interval the solution is exact: while the error e = goal - x exceeds
the band max_speed * time_constant the servo moves at max_speed (|e| falls linearly), inside the
band it decays as e exp(-t / time_constant). ``follow`` gives that solution, so the simulated
servo has no step-size error of its own. time_constant 0: a pure speed limit; max_speed 0: no
speed limit (the lag alone); both 0: the goal at once. No ROS here; compiled, so the plant's
compiled run (plant_run.py) calls it at every step.

In the simulator x is a tendon's displacement (m) and max_speed the tendon's speed (m/s): the
shaft's angular speed times the shaft radius.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def follow(position: np.ndarray, goal: np.ndarray, duration: float, time_constant: float,
           max_speed: float) -> np.ndarray:
    """Each servo's position after ``duration`` s toward its held goal (exact)."""
    out = np.empty_like(position)
    for i in range(position.shape[0]):
        e = goal[i] - position[i]
        sign = 1.0 if e >= 0.0 else -1.0
        mag = abs(e)
        t = duration
        if max_speed > 0.0:
            band = max_speed * time_constant
            if mag > band:  # speed-limited: straight toward the goal
                to_band = (mag - band) / max_speed
                if t <= to_band:
                    out[i] = position[i] + sign * max_speed * t
                    continue
                t -= to_band
                mag = band
        if time_constant > 0.0:
            mag *= math.exp(-t / time_constant)
        else:
            mag = 0.0
        out[i] = goal[i] - sign * mag
    return out
