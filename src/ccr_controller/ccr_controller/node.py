"""ccr_controller_node: the midpoint controller as a ROS 2 node (a thin shell over ControllerCore).

Subscribes ccr_common.topics.MIDPOINT (geometry_msgs/PointStamped, best effort: it hears either
kind of publisher; depth 1: a midpoint that arrives while an update runs replaces the one
waiting, so the next update takes the newest and never works through a backlog) and, with
state_source ``plant``, PLANT_STATE (ccr_msgs/PlantState, reliable); with midpoint_from_state
the plant state's own midpoint replaces MIDPOINT (not subscribed). With state_source ``model``
it also hears COMMAND_APPLIED (ccr_msgs/CommandApplied: when the driver or the simulator put each
command into effect), the samples of its delay estimate. Publishes TENDON_COMMAND
(ccr_msgs/TendonCommand), CONTROLLER_STATE (ccr_msgs/ControllerState), REFERENCE
(geometry_msgs/PointStamped) and, with the model source, LOOP_TIMING (ccr_msgs/LoopTiming) for
every control update, stamped with the input's own stamp (copied, never through float seconds),
and DIAGNOSTICS with the update times (median, p99, max), deadline misses (an update longer than
the measurement period) and skipped midpoints. Parameters: config/controller.yaml (params.py
says what each one means).

Safety: a midpoint older than midpoint_timeout (wall clock, so it also works while sim time is
stopped) or never received: the last command is held and republished at watchdog_rate, and
/diagnostics says WARN. Non-finite input: refused and logged. Non-finite result: zero tension
with the last finite displacements, ERROR on /diagnostics, until the ~/reset service
(std_srvs/Trigger). No NaN is ever published in a command. ControllerState.lyapunov is NaN when
the true inertia is unknown (true_inertia_scale: 0), as the message definition says.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from ccr_common import node as ccr_node
from ccr_common import qos, stamps, topics
from ccr_common.diagnostics import UpdateStats, kv
from ccr_common.fields import float_array
from ccr_common.runner import NodeProgram
from ccr_msgs.msg import CommandApplied, ControllerState, LoopTiming, PlantState, TendonCommand

from .core import ControllerCore, InputError, Output
from .params import NODE_NAME, SCHEMA, ControllerParameters, validate


def _set_xyz(field, v: np.ndarray) -> None:
    """Point / Vector3 field from a 3-vector."""
    x, y, z = np.asarray(v, dtype=float).tolist()
    field.x, field.y, field.z = x, y, z


class ControllerNode(Node):
    def __init__(self, **options: Any) -> None:
        """``options``: rclpy Node options (ccr_container gives each node its own cli_args)."""
        super().__init__(NODE_NAME, **options)
        self.params: ControllerParameters = ccr_node.declare(self, SCHEMA, validate)
        p = self.params
        self.core = ControllerCore(p)
        self.core.warm_up()
        self.frame_id = p.frame_id
        self.pub_cmd = self.create_publisher(TendonCommand, topics.TENDON_COMMAND,
                                             qos.reliable())
        self.pub_state = self.create_publisher(ControllerState, topics.CONTROLLER_STATE,
                                               qos.reliable())
        self.pub_ref = self.create_publisher(PointStamped, topics.REFERENCE, qos.reliable())
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.reliable())
        self.pub_timing = None
        self._make_messages()
        self.midpoint_from_state = (p.state_source == "plant"
                                    and bool(p.values["midpoint_from_state"]))
        if not self.midpoint_from_state:
            self.create_subscription(PointStamped, topics.MIDPOINT, self._on_midpoint,
                                     qos.newest_sample())
        if p.state_source == "plant":
            self.create_subscription(PlantState, topics.PLANT_STATE, self._on_plant_state,
                                     qos.reliable())
        else:
            self.pub_timing = self.create_publisher(LoopTiming, topics.LOOP_TIMING,
                                                    qos.reliable())
            self.create_subscription(CommandApplied, topics.COMMAND_APPLIED,
                                     self._on_command_applied, qos.reliable())
        #: the updates' wall time from the input's receipt to the command's publication
        self.stats = UpdateStats(deadline=p.measurement_period)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.started_wall = time.monotonic()
        self.last_midpoint_wall: float | None = None
        self.refused = 0
        self.updates = 0
        self.holding = False
        self.last_command_stamp: Time | None = None
        #: (stamp, receipt) of the last plant state, answered by poll() if its midpoint is late
        self._waiting: tuple[Time, float] | None = None
        self.fault_logged = False
        self.create_timer(1.0 / p.watchdog_rate, self._watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"ccr_controller_node ready: mode={p.mode} state_source={p.state_source} "
            f"scenario={p.scenario} frame={p.reference_frame} n={self.core.chain.n} "
            f"tendons={self.core.names}")

    # ------------------------------------------------------------------ inputs
    def _stamp_of(self, header) -> Time:
        """The input's stamp, or the node clock's now for an unstamped (zero) one."""
        if header.stamp.sec > 0 or header.stamp.nanosec > 0:
            return header.stamp
        return self.get_clock().now().to_msg()

    def _on_midpoint(self, msg: PointStamped) -> None:
        received = time.monotonic()
        x = np.array([msg.point.x, msg.point.y, msg.point.z])
        stamp = self._stamp_of(msg.header)
        skipped = self.core.skipped
        try:
            out = self.core.on_midpoint(stamps.to_seconds(stamp), x)
        except InputError as exc:
            self._refuse(exc)
            return
        self.stats.skipped(self.core.skipped - skipped)
        self.last_midpoint_wall = received
        self._publish(out, stamp, received)

    def _on_plant_state(self, msg: PlantState) -> None:
        wall = time.monotonic()
        mid = None
        if self.midpoint_from_state:
            mid = np.array([msg.midpoint.x, msg.midpoint.y, msg.midpoint.z])
        stamp = self._stamp_of(msg.header)
        try:
            out = self.core.on_plant_state(stamps.to_seconds(stamp), np.array(msg.q),
                                           np.array(msg.qdot), wall, midpoint=mid)
        except InputError as exc:
            self._refuse(exc)
            return
        if mid is not None:
            self.last_midpoint_wall = wall
        # a state that waits for its midpoint is answered later (the watchdog's poll)
        self._waiting = (stamp, wall)
        self._publish(out, stamp, wall)

    def _on_command_applied(self, msg: CommandApplied) -> None:
        """A delay sample from capture to actuation (model source)."""
        # in integer nanoseconds: epoch times in float seconds lose tens of nanoseconds
        self.core.on_command_applied(
            1e-9 * (stamps.to_ns(msg.applied) - stamps.to_ns(msg.header.stamp)))

    def _refuse(self, exc: Exception) -> None:
        self.refused += 1
        self.get_logger().error(f"input refused: {exc}", throttle_duration_sec=1.0)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.core.reset()
        self.fault_logged = False
        response.success = True
        response.message = "controller reset: theta_hat nominal, model at rest, fault cleared"
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ outputs
    def _make_messages(self) -> None:
        """One message of each kind, refilled per update (a publish copies it out at once):
        in lockstep an update comes every 0.35 ms of sim time, and building messages from
        scratch was a measurable share of it."""
        self._cmd = TendonCommand(names=list(self.core.names))
        self._cmd.header.frame_id = self.frame_id
        self._state = ControllerState(mode=self.params.mode)
        self._state.header.frame_id = self.frame_id
        self._ref = PointStamped()
        self._ref.header.frame_id = self.frame_id

    def _command_msg(self, stamp: Time) -> TendonCommand:
        c = self.core.last_command
        msg = self._cmd
        msg.header.stamp = stamp
        msg.tension = float_array(c.tension)
        msg.displacement = float_array(c.displacement)
        msg.saturated = [bool(v) for v in c.saturated]
        return msg

    def _publish(self, out: Output | None, stamp: Time, received: float) -> None:
        """The update's messages, stamped with the input's stamp; ``received``: the input's
        receipt on the monotonic clock (the update time runs from it)."""
        if out is None:
            if self.core.fault is not None:
                self._on_fault()
            return
        self.updates += 1
        self.holding = False
        self.last_command_stamp = stamp
        self.pub_cmd.publish(self._command_msg(stamp))
        compute = time.monotonic() - received
        self.stats.record(compute)
        if self.pub_timing is not None:
            self._publish_timing(stamp, compute)
        s = out.step
        st = self._state
        st.header.stamp = stamp
        _set_xyz(st.x, s.x)
        _set_xyz(st.x_desired, s.x_d)
        _set_xyz(st.error, s.e)
        st.error_norm = float(np.linalg.norm(s.e))
        st.s = float_array(s.s)
        st.theta_hat = float_array(s.theta_hat)
        st.tau = float_array(s.tau_p)
        st.lyapunov = float(s.V)
        st.saturation_events = int(s.saturation_events)
        self.pub_state.publish(st)
        ref = self._ref
        ref.header.stamp = stamp
        _set_xyz(ref.point, s.x_d)
        self.pub_ref.publish(ref)

    def _publish_timing(self, stamp: Time, compute: float) -> None:
        assert self.pub_timing is not None and self.core.model is not None
        msg = LoopTiming()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frame_id
        now = self.get_clock().now().nanoseconds
        msg.input_age = 1e-9 * (now - stamps.to_ns(stamp))
        msg.compute_time = compute
        msg.delay_estimate = self.core.model.delay.value
        msg.horizon = self.core.horizon
        msg.skipped_inputs = self.core.skipped
        self.pub_timing.publish(msg)

    def _on_fault(self) -> None:
        if not self.fault_logged:
            self.get_logger().error(f"controller fault, commanding zero tension and holding the "
                                    f"displacements: {self.core.fault}")
            self.fault_logged = True
        self._republish()

    def _republish(self) -> None:
        """Send the held command again, stamped as the command it repeats.

        A fresh stamp would pass for the answer to the current period of a lockstep simulator
        (which matches commands to periods by stamp) and make runs depend on timing. Before the
        first update there is nothing to repeat: the driver holds the servos by itself.
        """
        if self.last_command_stamp is not None:
            self.pub_cmd.publish(self._command_msg(self.last_command_stamp))

    def _watchdog(self) -> None:
        now = time.monotonic()
        late = self.core.poll(now)
        if late is not None and self._waiting is not None:
            self._publish(late, *self._waiting)
        last = self.last_midpoint_wall
        age = now - (last if last is not None else self.started_wall)
        stale = age > self.params.midpoint_timeout
        # the fully qualified name tells rigs apart on the global /diagnostics
        status = DiagnosticStatus(name=f"{self.get_fully_qualified_name()}: control",
                                  hardware_id="ccr")
        if self.core.fault is not None:
            self._on_fault()
            status.level = DiagnosticStatus.ERROR
            status.message = f"fault, zero tension: {self.core.fault}"
        elif stale:
            if not self.holding:
                what = "missing" if last is None else f"stale ({age:.2f} s)"
                self.get_logger().warning(f"midpoint {what}: holding the last command")
                self.holding = True
            self._republish()
            status.level = DiagnosticStatus.WARN
            status.message = ("midpoint missing: holding the initial command" if last is None
                              else f"midpoint stale for {age:.2f} s: holding the last command")
        else:
            status.level = DiagnosticStatus.OK
            status.message = "running"
        status.values = [
            kv("mode", self.params.mode),
            kv("state_source", self.params.state_source),
            kv("midpoint_age_s", "inf" if last is None else f"{age:.3f}"),
            kv("refused_inputs", self.refused),
            kv("saturation_events", self.core.controller.saturation_events),
            # matched by this writer: a run waits for every subscriber the graph shows
            # (ccr_bringup/graph_watch.py), or its first commands may reach no one
            kv("command_subscribers", self.pub_cmd.get_subscription_count()),
            *self.stats.key_values(),
        ]
        if self.core.model is not None:
            status.values += [kv("scheme", self.params.scheme),
                              kv("delay_estimate_s", f"{self.core.model.delay.value:.4f}"),
                              kv("delay_samples", self.core.model.delay.samples),
                              kv("horizon_s", f"{self.core.horizon:.4f}")]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [status]
        self.pub_diag.publish(arr)


# the model warms up (compiles) inside the constructor, before 'ready'; the stop flag keeps a
# signal from raising inside a compiled model period (numba calls back into Python there, and
# the interrupt surfaced as a SystemError)
#: the executable (main) and a ccr_container's way to run this node
PROGRAM = NodeProgram("ccr_controller_node", ControllerNode, config_errors=(OSError, ValueError))


def main(argv: list[str] | None = None) -> int:
    return PROGRAM.main(argv)


if __name__ == "__main__":
    sys.exit(main())
