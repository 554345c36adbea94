# A tendon command as it took effect, published by whoever applies it: the servo driver right
# after the bus write of its goals, or the simulated plant when it starts to hold it. Only
# fresh commands are reported (not the driver's holds; during a resume ramp, the goals written).
# The loop's delay from capture to actuation is applied - header.stamp: both are on the graph's
# clock (the system clock on the rig and in the rehearsal, sim time under a simulator that
# publishes /clock).

# stamp: the applied command's own stamp (that of the measurement it answers);
# frame_id: the applier's name.
std_msgs/Header header

# When the command took effect, on the same clock as the stamps.
builtin_interfaces/Time applied

# Tendon-pair names, parallel to displacement.
string[] names

# Signed tendon displacements as applied [m] (after the driver's tick rounding and clamps).
float64[] displacement
