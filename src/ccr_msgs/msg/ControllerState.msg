# Internal state of the midpoint controller, published once per control step.

# stamp: time of the control step; frame_id: the world frame of x and x_desired.
std_msgs/Header header

# Control law in use: "adaptive", "nominal" or "baseline".
string mode

# Measured rod midpoint x [m], world frame.
geometry_msgs/Point x

# Desired midpoint x_d [m], world frame.
geometry_msgs/Point x_desired

# Task-space error e = x_desired - x [m].
geometry_msgs/Vector3 error

# Euclidean norm of error [m].
float64 error_norm

# Sliding variable s (one entry per generalized coordinate; units of qdot).
float64[] s

# Parameter estimate theta_hat (screw-inertia parameters rho*Jx, rho*Jy, rho*Jz,
# rho*A per body; [kg m] for the rotational ones, [kg/m] for rho*A).
float64[] theta_hat

# Generalized control force tau (one entry per generalized coordinate; SI, the
# conjugate of q: N m or N).
float64[] tau

# Lyapunov function value V [J]; NaN when the controller cannot compute it.
float64 lyapunov

# Number of transitions of any tendon tension into its bound since start.
uint32 saturation_events
