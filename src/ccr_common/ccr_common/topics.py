"""Topic names of the CCR graph and the history depths of its streams, the one place that
defines them.

The graph's own topics are relative (`ccr/...`): each node resolves them in its namespace, so
`--ros-args -r __ns:=/rig2` (or `ccr-launch GRAPH namespace:=/rig2`) moves the whole graph to
/rig2/ccr/..., and without a namespace they are /ccr/... as before. /clock and /diagnostics stay
global, as ROS expects: rclpy's time source subscribes /clock and diagnostic aggregators listen
on /diagnostics. A namespaced graph on sim time gets its own clock by a remap
(`-r /clock:=/rig2/clock`, which ccr-launch adds; rclpy's time source follows it), and its
diagnostics are told apart by the node's fully qualified name in each status name.

Plain strings and numbers (no ROS import), so that nodes, recorders and analysis scripts share
them without depending on one another; qos.py builds the QoS profiles from the depths.
"""

from collections.abc import Collection

#: the first part of every graph topic's relative name (no name has a later `ccr` part, so
#: the recorded namespace of a topic is what comes before its last `ccr`)
GRAPH_ROOT = "ccr"

CLOCK = "/clock"
MARKERS = "ccr/vicon/markers"
MIDPOINT = "ccr/midpoint"
TIP_POSES = "ccr/tip_poses"
REFERENCE = "ccr/reference"
TENDON_COMMAND = "ccr/tendon_command"
CONTROLLER_STATE = "ccr/controller_state"
PLANT_STATE = "ccr/plant_state"
CHAIN_ESTIMATE = "ccr/chain_estimate"
MOTOR_STATES = "ccr/motor_states"
#: ccr_msgs/CommandApplied: each fresh command as it took effect (driver: its bus write;
#: simulator in displacement mode: the plant step that starts holding it)
COMMAND_APPLIED = "ccr/command_applied"
#: ccr_msgs/LoopTiming: the controller's view of the loop's timing, one per update
LOOP_TIMING = "ccr/loop_timing"
#: the emulated servos' shaft angles and goals (ccr_dynamixel_emulator_node, rehearsal graph)
SERVO_STATES = "ccr/servo_states"
SERVO_GOALS = "ccr/servo_goals"
DIAGNOSTICS = "/diagnostics"
#: visualization_msgs/MarkerArray of the chain's shape (ccr_common.shape_markers): the
#: simulator's true one and the bridge's estimate
SHAPE = "ccr/shape"
SHAPE_ESTIMATE = "ccr/shape_estimate"
#: geometry_msgs/PoseArray of the capture system's rigid bodies (capture frame, source order)
SUBJECT_POSES = "ccr/vicon/subject_poses"

#: keep-last depth of sensor streams (markers, midpoint) at their publishers: what a reliable
#: reader (the recorder) can fall behind by and still lose nothing, 2 s at the rig's 25 Hz (a
#: recorder at normal priority beside the loop's SCHED_FIFO nodes on a busy 2-core machine missed
#: midpoints another reader heard at depth 5)
SENSOR_DEPTH = 50
#: keep-last depth of a control path's input (the bridge's markers, the controller's
#: midpoint, the driver's commands): a sample that waits is worthless, so only the newest
#: one is ever taken and an older one still queued is replaced
NEWEST_DEPTH = 1
#: keep-last depth of reliable command and state streams
COMMAND_DEPTH = 10


def normalize_namespace(namespace: str) -> str:
    """'' or '/' -> '/'; 'rig2' or '/rig2/' -> '/rig2'. ValueError for a name ROS refuses."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else "/"
    if ns != "/" and not all(_is_token(t) for t in ns[1:].split("/")):
        raise ValueError(f"namespace {namespace!r}: expected /name[/name...] of letters, "
                         "digits and underscores, each part starting with a letter or _")
    return ns


def resolve(name: str, namespace: str = "/") -> str:
    """The absolute topic a node in `namespace` uses for `name` (no remaps applied)."""
    if name.startswith("/"):
        return name
    ns = normalize_namespace(namespace)
    return f"{ns.rstrip('/')}/{name}"


def find_recorded(recorded: Collection[str], name: str) -> str | None:
    """The one recorded topic that is `name` in some namespace (/ccr/x, /rig2/ccr/x for ccr/x),
    None if none is; ValueError naming them when several namespaces recorded it."""
    if name.startswith("/"):
        return name if name in recorded else None
    hits = sorted(t for t in recorded if t == "/" + name or t.endswith("/" + name))
    if len(hits) > 1:
        raise ValueError(f"topic {name!r} is recorded in several namespaces ({', '.join(hits)}): "
                         "name the one to use by its full name")
    return hits[0] if hits else None


def graph_name(recorded: str) -> str:
    """The name to publish a recorded topic under so that it lands in the publisher's own
    namespace: /ccr/midpoint and /rig2/ccr/midpoint -> ccr/midpoint, a remapped /rig2/clock ->
    /clock (which the node's own remap moves); anything else (/diagnostics) as recorded."""
    parts = recorded.strip("/").split("/")
    if GRAPH_ROOT in parts:
        last = len(parts) - 1 - parts[::-1].index(GRAPH_ROOT)
        return "/".join(parts[last:])
    if parts[-1] == CLOCK.strip("/"):
        return CLOCK
    return recorded


def _is_token(token: str) -> bool:
    return bool(token) and (token[0].isalpha() or token[0] == "_") and all(
        c.isalnum() or c == "_" for c in token) and token.isascii()
