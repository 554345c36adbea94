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
#: the emulated servos' shaft angles and goals (ccr_dynamixel_emulator_node, rehearsal graph)
SERVO_STATES = "/ccr/servo_states"
SERVO_GOALS = "/ccr/servo_goals"
DIAGNOSTICS = "/diagnostics"

#: keep-last depth of sensor streams (markers, midpoint): late samples are worthless
SENSOR_DEPTH = 5
#: keep-last depth of reliable command and state streams
COMMAND_DEPTH = 10
