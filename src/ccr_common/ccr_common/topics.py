"""Topic names of the CCR graph and the history depths of its streams, the one place that
defines them.

Plain strings and numbers (no ROS import), so that nodes, recorders and analysis scripts share
them without depending on one another; qos.py builds the QoS profiles from the depths.
"""

CLOCK = "/clock"
MARKERS = "/ccr/vicon/markers"
MIDPOINT = "/ccr/midpoint"
TIP_POSES = "/ccr/tip_poses"
REFERENCE = "/ccr/reference"
TENDON_COMMAND = "/ccr/tendon_command"
CONTROLLER_STATE = "/ccr/controller_state"
PLANT_STATE = "/ccr/plant_state"
CHAIN_ESTIMATE = "/ccr/chain_estimate"
MOTOR_STATES = "/ccr/motor_states"
DIAGNOSTICS = "/diagnostics"
#: visualization_msgs/MarkerArray of the chain's shape (ccr_common.shape_markers): the
#: simulator's true one and the bridge's estimate
SHAPE = "/ccr/shape"
SHAPE_ESTIMATE = "/ccr/shape_estimate"
#: geometry_msgs/PoseArray of the capture system's rigid bodies (capture frame, source order)
SUBJECT_POSES = "/ccr/vicon/subject_poses"

#: keep-last depth of sensor streams (markers, midpoint): late samples are worthless
SENSOR_DEPTH = 5
#: keep-last depth of reliable command and state streams
COMMAND_DEPTH = 10
