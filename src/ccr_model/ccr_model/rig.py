"""The rig's constants that its system description does not hold: the one place each is written.

The geometry, materials and tendon routing are data (config/ccr_two_arm.yaml); these are the
numbers of the paper's setup and of the simulated plant that several packages need as a
default. A node's parameter takes its default from here; a module that needs the value imports
it rather than writing the number again.
"""

from __future__ import annotations

#: N, the bound on every tendon pair's tension |u| (Table I; Section V)
TENSION_BOUND = 20.0

#: s, the Baumgarte time T that keeps the loop constraints closed in the plant's KKT solve:
#: A qdd + Adot qd + 2/T A qd + e/T^2 = 0 (fast enough to hold the loops at the paper's steps,
#: slow against them: T >> dt)
BAUMGARTE_TIME = 0.01

#: the true plant's screw inertia over the nominal (mass and gravity), as in the paper's study
TRUE_INERTIA_SCALE = 0.7

#: s, the rig's sample period: Vicon frames, midpoints and servo commands at 25 Hz
SAMPLE_PERIOD = 0.04
#: Hz, the same as a rate
SAMPLE_RATE = 1.0 / SAMPLE_PERIOD

#: s, the paper's control and integration step of each scenario (Table II)
REGULATION_DT = 3.5e-4
TRACKING_DT = 4e-4

#: m, diameter of the servo shafts that wind the tendons: not in the paper, a placeholder
#: until measured on the rig (the driver and the simulated servos must agree on it)
SHAFT_DIAMETER = 0.01
