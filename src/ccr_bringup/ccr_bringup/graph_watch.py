"""ccr-experiment's view of a running graph: a background rclpy node that tells when the graph
is wired (so a run may start) and how much sim time the controller has run (so it may stop),
and asks the paused sim to run."""

from __future__ import annotations

import threading
from pathlib import Path

from ccr_bringup.launch_file import namespace_remaps
from ccr_bringup.recording import NODE_NAME, TAKER_SUFFIX
from ccr_bringup.rosutil import take_serialized
from ccr_common import stamps, topics
from ccr_controller.params import NODE_NAME as CONTROLLER_NODE

#: topics whose recording a run cannot do without (the recorder must be on them first)
RECORDED = (topics.MARKERS, topics.MIDPOINT, topics.TENDON_COMMAND, topics.CONTROLLER_STATE,
            topics.PLANT_STATE, topics.CLOCK)
RECORDER_NODE = NODE_NAME
#: the nodes whose subscriptions are the recorder's (its take mode subscribes on a second one)
RECORDER_SUBSCRIBERS = (RECORDER_NODE, RECORDER_NODE + TAKER_SUFFIX)
#: a run's samples are the controller's state and command of one stamp (run_record.py)
SAMPLE_TOPICS = (topics.CONTROLLER_STATE, topics.TENDON_COMMAND)
#: relative: the sim of this graph's namespace
SIM_PAUSE_SERVICE = "ccr_sim/pause"
#: GraphWatch's node (and, with TAKER_SUFFIX, the node of its states' subscription)
WATCH_NODE = "ccr_experiment"
#: s between two takes of the controller's queued states (GraphWatch)
STATE_TAKE_PERIOD = 0.02
#: the controller's states GraphWatch's queue holds: every state of a take period, also at
#: the lockstep graph's rate in real time (2,857 per s), so none is dropped before it is seen
STATE_QUEUE = 1000


class GraphWatch:
    """A background rclpy node that sees the graph: the stamps of the controller's first and
    latest updates, whether the graph is wired (its subscriptions seen in the ROS graph and the
    recorder's matched to their publishers, from the recorder's /diagnostics), and the sim's
    pause service; in `namespace` (with the graph's clock remap, so it resolves every name as
    the graph's nodes do).

    The controller's states come with every update, about 2,900 per second of sim time in the
    lockstep `sim` graph; woken by the executor for each, this process took half of one of the
    graph's two cores and slowed the graph by about a third (docs/lockstep.md). They are taken
    instead, still serialized, every STATE_TAKE_PERIOD from a subscription on a second node
    the executor never waits on (as the recorder's take mode does), and only the first and the
    last of each take are deserialized: their stamps are all it needs.
    """

    def __init__(self, namespace: str = "/") -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.serialization import deserialize_message
        from std_srvs.srv import SetBool

        from ccr_common import qos
        from ccr_msgs.msg import ControllerState

        self._rclpy = rclpy
        self._SetBool = SetBool
        self._deserialize = deserialize_message
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        remaps = [a for old, new in namespace_remaps(namespace) for a in ("-r", f"{old}:={new}")]
        cli_args = ["--ros-args", *remaps] if remaps else None
        self._node = rclpy.create_node(WATCH_NODE, context=self._context, namespace=namespace,
                                       cli_args=cli_args)
        self.namespace = self._node.get_namespace()
        self.first_update: float | None = None
        self.last_update = -1.0
        #: the recorder's newest status values, by its output (each run has its own bag)
        self.recorder_values: dict[str, dict[str, str]] = {}
        self._recorder_status = f"{self.namespace.rstrip('/')}/{RECORDER_NODE}: recording"
        #: the controller's newest status values (its /diagnostics)
        self.controller_values: dict[str, str] | None = None
        self._controller_status = f"{self.namespace.rstrip('/')}/{CONTROLLER_NODE}: control"
        # the states' subscription: on a node nobody spins, taken in _spin (class docstring)
        self._taker = rclpy.create_node(WATCH_NODE + TAKER_SUFFIX, context=self._context,
                                        namespace=namespace, start_parameter_services=False,
                                        cli_args=cli_args)
        self._ControllerState = ControllerState
        self._states = self._taker.create_subscription(
            ControllerState, topics.CONTROLLER_STATE, lambda _msg: None,
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_QUEUE,
                       reliability=ReliabilityPolicy.RELIABLE), raw=True)
        self._node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                       qos.reliable())
        self._pause = self._node.create_client(SetBool, SIM_PAUSE_SERVICE)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _take_states(self) -> None:
        """Take every queued controller state; the first and latest stamps from them."""
        taken = take_serialized(self._states, self._ControllerState, STATE_QUEUE)
        if not taken:
            return
        if self.first_update is None:
            self.first_update = self._stamp(taken[0][0])
        self.last_update = max(self.last_update, self._stamp(taken[-1][0]))

    def _stamp(self, data: bytes) -> float:
        return stamps.to_seconds(self._deserialize(data, self._ControllerState).header.stamp)

    def _on_diagnostics(self, msg) -> None:
        for st in msg.status:
            if st.name == self._recorder_status:
                self.recorder_values[st.hardware_id] = {kv.key: kv.value for kv in st.values}
            elif st.name == self._controller_status:
                self.controller_values = {kv.key: kv.value for kv in st.values}

    def elapsed(self) -> float:
        """Sim time the controller has run: the stamps of its first and latest updates (its
        reference starts at the first; counted by updates, so a stalled controller or a
        sim that ran ahead does not count)."""
        return -1.0 if self.first_update is None else self.last_update - self.first_update

    def missing(self, ready: tuple[tuple[str, str], ...], bag: Path | None = None) -> list[str]:
        """What is not wired yet: the launch file's (topic, node) subscriptions, the recorder
        on every published topic of RECORDED and always on the two that make a sample (the
        controller's states and commands: a publisher this node has not discovered yet must
        not let the run start unrecorded), and this node on the controller's states. A
        subscription in the ROS graph may not have matched its publishers yet (the first
        samples were lost so): with `bag` (the recorder's output), the recorder's status must
        also show each of those subscriptions matched to every publisher this node sees, and
        this node's own subscription must have matched the controller, and the controller's
        command writer every subscriber of its commands (the sim or the driver among them: a
        command sent before it matched its applier would be lost, and the run would start
        with the plant at rest while the reference runs)."""
        node = self._node
        name = node.resolve_topic_name  # relative names in this namespace, remaps applied
        recorded = [t for t in RECORDED
                    if t in SAMPLE_TOPICS or node.count_publishers(name(t)) > 0]
        want = [(t, (n,)) for t, n in ready] + [(t, RECORDER_SUBSCRIBERS) for t in recorded]
        out = [f"{ns[0]} on {name(t)}" for t, ns in want
               if not any(i.node_name in ns and i.node_namespace == self.namespace
                          for i in node.get_subscriptions_info_by_topic(name(t)))]
        out += [f"a publisher of {name(t)}" for t in SAMPLE_TOPICS
                if node.count_publishers(name(t)) == 0]
        if bag is not None:
            values = self.recorder_values.get(str(bag))
            if values is None:
                out.append(f"the status of {RECORDER_NODE} recording {bag}")
            else:
                for t in recorded:
                    have = int(values.get(f"publishers {name(t)}", "0"))
                    need = max(node.count_publishers(name(t)), 1)
                    if have < need:
                        out.append(f"{RECORDER_NODE} matched to {need} publisher(s) of "
                                   f"{name(t)} ({have} so far)")
            cmd = name(topics.TENDON_COMMAND)
            want = node.count_subscribers(cmd)
            have = (self.controller_values or {}).get("command_subscribers")
            if have is None:
                out.append(f"the status of {CONTROLLER_NODE}")
            elif int(have) < want:
                out.append(f"{CONTROLLER_NODE} matched to {want} subscriber(s) of {cmd} "
                           f"({have} so far)")
            if self._states.get_publisher_count() == 0:
                out.append(f"this node matched to the publisher of {name(topics.CONTROLLER_STATE)}")
        if not self._pause.service_is_ready():
            out.append(f"the service {self._pause.srv_name}")
        return out

    def start_sim(self) -> None:
        """Ask the sim to run (it was started paused); the answer is not waited for."""
        self._pause.call_async(self._SetBool.Request(data=False))

    def _spin(self) -> None:
        while self._context.ok() and not self._stopping.is_set():
            try:
                self._executor.spin_once(timeout_sec=STATE_TAKE_PERIOD)
                self._take_states()
            except Exception:  # shutdown while spinning
                return

    def reset(self) -> None:
        self.first_update = None
        self.last_update = -1.0
        self.recorder_values.clear()
        self.controller_values = None

    def close(self) -> None:
        """Leave the graph: the nodes go before the context, or their endpoints stay in
        other processes' graphs (a later rig in the domain saw this one's subscription)."""
        self._stopping.set()
        self._thread.join(timeout=2.0)
        self._executor.shutdown(timeout_sec=0.0)
        self._taker.destroy_node()
        self._node.destroy_node()
        self._rclpy.shutdown(context=self._context)

