# Command for the antagonistic tendon pairs, one entry per pair.
# All arrays are parallel to `names` (same length, same order).

# stamp: time the command was computed.
std_msgs/Header header

# Tendon-pair names, e.g. "u1", "u2", "u3".
string[] names

# Signed pair tension [N]: positive pulls the "+" tendon of the pair
# (bending toward it), negative the "-" tendon. Already clipped to the bound.
float64[] tension

# Signed tendon displacement [m]: length of the "+" tendon pulled in
# (negative: paid out). Used by the servo driver and the displacement-driven sim.
float64[] displacement

# True where the requested tension was clipped to the bound.
bool[] saturated
