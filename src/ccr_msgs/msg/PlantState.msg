# Ground-truth state of the simulated closed-chain plant (simulator only).

# stamp: simulation time of the state; frame_id: the world frame.
std_msgs/Header header

# Generalized coordinates q (strain-basis coefficients and rod base pose;
# SI: 1/m for curvatures, m and rad for the free base).
float64[] q

# Generalized velocities qdot (time derivatives of q, per second).
float64[] qdot

# Rod midpoint position [m], world frame.
geometry_msgs/Point midpoint

# Norm of the loop-closure position error (both joints stacked) [m].
float64 constraint_error

# Kinetic energy 1/2 qdot^T M qdot [J].
float64 kinetic_energy

# Potential energy, elastic + gravitational [J].
float64 potential_energy

# Tendon-pair tensions applied to the plant in this step [N].
float64[] tension
