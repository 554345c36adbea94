# One motion-capture frame: every labelled marker the source knows, visible or not.
# The three arrays are parallel (same length, same order).

# stamp: time the frame was captured (sim time under the simulator);
# frame_id: the Vicon/world frame the positions are expressed in.
std_msgs/Header header

# Marker labels, e.g. "arm1_tip_0", "base_2". Stable across frames.
string[] names

# Marker positions in the frame named by header.frame_id [m].
# An occluded marker carries (0, 0, 0) here; read the flag, not the value.
geometry_msgs/Point[] positions

# True where the marker was not seen in this frame.
bool[] occluded

# Frame counter of the capture system (monotonic, starts anywhere).
uint64 frame_number
