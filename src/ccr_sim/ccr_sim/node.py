"""``ccr_sim_node``: the simulated rig as a ROS 2 node, a thin shell around the simulation
(simulation.py) and its timing mode's engine (realtime.py: wall-clock paced, on a thread of its
own; lockstep.py: deterministic, one period per matching command).

Publishes /clock (rosgraph_msgs/Clock, the graph's sim time), /ccr/plant_state (ground
truth), /ccr/vicon/markers (simulated Vicon frames) and, with ``publish_midpoint``, the true
midpoint on /ccr/midpoint (perfect sensing), the true shape on /ccr/shape
(visualization_msgs/MarkerArray of the backbone curves, ccr_common.shape_markers) at
``shape_rate`` Hz of sim time (in lockstep only with ``shape_in_lockstep``); /diagnostics
once per ``diagnostics_period`` of wall time and at once when a command is rejected.
Subscribes /ccr/tendon_command (or, with ``actuation_source: servo_states``, /ccr/servo_states,
the servos' shaft angles); with the command source, publishes ccr_msgs/CommandApplied on
/ccr/command_applied whenever the plant starts holding a new displacement command: its stamp
copied, ``applied`` the stamp (stamp_clock) of the plant step from which it holds it, the
displacements held.
Services: ``~/reset`` (std_srvs/Trigger: back to the zero-tension equilibrium at rest, sim time
goes on) and ``~/pause`` (std_srvs/SetBool: true pauses, false resumes).

Commands are validated here, in the executor's thread, and handed to the engine. The
simulator's own clock is wall time; it never follows /clock (it is /clock).
Run: ``ccr_sim_node --ros-args --params-file src/ccr_sim/config/sim.yaml [-p key:=value]``.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray as ShapeMarkers

from ccr_common import node as ccr_node
from ccr_common import qos, stamps, topics
from ccr_common.diagnostics import kv
from ccr_common.params import ParameterError, is_ros_own
from ccr_common.runner import NodeProgram
from ccr_common.shape_markers import shape_markers
from ccr_model.backbone import chain_shape
from ccr_model.config import SystemConfigError
from ccr_msgs.msg import CommandApplied, MarkerArray, PlantState, TendonCommand

from .actuation import MODES, CommandError, parse_command
from .engine import Engine, Hooks
from .lockstep import LockstepEngine
from .markers import MarkerConfigError
from .messages import (
    WORLD_FRAME,
    command_applied_msg,
    marker_msg,
    midpoint_msg,
    plant_state_msg,
)
from .params import NODE_NAME, SCHEMA, SimParams, occluded_names
from .realtime import RealtimeEngine
from .simulation import Simulation

RESET_SERVICE = "~/reset"
PAUSE_SERVICE = "~/pause"
_DIAG_MIN_INTERVAL = 0.1  # s between rejection-triggered diagnostics


def _fmt(value: float | None) -> str:
    return "none" if value is None else f"{value:.4f}"


class SimNode(Node):
    def __init__(self, **options: Any) -> None:
        """``options``: rclpy Node options (ccr_container gives each node its own cli_args)."""
        super().__init__(NODE_NAME, **options)
        self.param_rejections = 0
        self.last_rejection = ""
        self.params: SimParams = ccr_node.declare(self, SCHEMA, SimParams.from_mapping,
                                                  on_refused=self._refuse_parameter)
        p = self.params
        self.get_logger().info(f"solving the zero-tension equilibrium of {p.system_path} "
                               f"(inertia scale {p.inertia_scale})")
        self.sim = Simulation(p)
        self._lockstep = p.timing_mode == "lockstep"
        hooks = Hooks(emit=self._publish_due, diverged=self._on_diverged,
                      repeat=self._republish, applied=self._on_applied)
        self.engine: Engine = (LockstepEngine(self.sim, p, hooks) if self._lockstep else
                               RealtimeEngine(self.sim, p, hooks, crashed=self._on_crash))
        self.accepted = 0
        self.rejected = 0
        self._logged_at: dict[str, float] = {}  # rejection reason -> when last logged
        self._diag_due = False
        self._last_diag = 0.0

        self._clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, qos.reliable())
        self._state_pub = self.create_publisher(PlantState, topics.PLANT_STATE, qos.reliable())
        self._marker_pub = self.create_publisher(MarkerArray, topics.MARKERS,
                                                 qos.sensor_publisher())
        self._mid_pub = None
        if p.publish_midpoint:
            self._mid_pub = self.create_publisher(PointStamped, topics.MIDPOINT,
                                                  qos.sensor_publisher())
        self._shape_pub = None
        if p.publishes_shape:
            self._shape_pub = self.create_publisher(ShapeMarkers, topics.SHAPE, qos.reliable())
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.reliable())
        self._coupling = None
        self._applied_pub = None
        if p.actuation_source == "servo_states":
            # the rehearsal: the servo shafts wind the tendons, the controller's commands reach
            # the plant only through the driver and the servos
            self._coupling = p.servo_coupling
            if len(self._coupling.joints) != self.sim.actuator.m:
                raise ParameterError("servo_joints", f"{len(self._coupling.joints)} joints for "
                                     f"{self.sim.actuator.m} actuated pairs "
                                     f"{list(self.sim.actuator.names)}")
            self.create_subscription(JointState, topics.SERVO_STATES, self._on_servo_states,
                                     qos.sensor_subscriber())
        else:
            self.create_subscription(TendonCommand, topics.TENDON_COMMAND, self._on_command,
                                     qos.reliable())
            # displacement commands as they take effect (the driver's message on the rig)
            self._applied_pub = self.create_publisher(CommandApplied, topics.COMMAND_APPLIED,
                                                      qos.reliable())
        self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        self.create_service(SetBool, PAUSE_SERVICE, self._on_pause)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(p.diagnostics_period, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ------------------------------------------------------------------ lifecycle (run_node)
    def on_start(self) -> None:
        mid0 = self.sim.midpoint().round(5)  # before the simulation thread owns the state
        self.engine.start()
        if isinstance(self.engine, LockstepEngine):
            self.create_timer(self.engine.resend_check_period, self.engine.resend_if_waiting,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        p = self.params
        self.get_logger().info(
            f"ready: timing_mode={p.timing_mode} actuation_mode={self.sim.actuator.mode} "
            f"dt={self.sim.dt:g} s control_period={p.control_period:g} s "
            f"plant_state_rate={p.plant_state_rate:g} Hz marker_rate={p.marker_rate:g} Hz "
            f"shape_rate={p.shape_rate if p.publishes_shape else 0:g} Hz "
            f"publish_midpoint={p.publish_midpoint} stamp_clock={p.stamp_clock} "
            f"midpoint0={mid0}"
            + (" (paused: call ~/pause with false to start)" if p.start_paused else ""))

    def on_close(self, _signum: int | None = None) -> None:
        self.engine.stop()

    def _on_crash(self, exc: BaseException) -> None:
        if not rclpy.ok():
            return
        self.get_logger().fatal("simulation thread failed:\n"
                                + "".join(traceback.format_exception(exc)))
        rclpy.try_shutdown()

    def _on_diverged(self, reason: str) -> None:
        self.get_logger().error(f"{reason}; simulation halted, call "
                                f"{self.get_fully_qualified_name()}/reset")

    # ------------------------------------------------------------------ publishing
    def _publish_due(self, due: frozenset[str]) -> list[tuple[Any, Any]]:
        """Publish the outputs due at the current step (the engine's lock is held); returns
        what was sent."""
        if not due:
            return []
        sim = self.sim
        stamp_ns = sim.stamp_ns  # on the stamp clock; /clock carries sim time
        sent: list[tuple[Any, Any]] = []
        # realtime: /clock with every output (each is due on the clock's grid or between its
        # ticks); lockstep: only on its own rate, the stamps carry the time
        if "clock" in due or not self._lockstep:
            clock = ClockMsg()
            stamps.set_ns(clock.clock, sim.t_ns)
            sent.append((self._clock_pub, clock))
        if "plant_state" in due or "boundary" in due:
            sent.append((self._state_pub, plant_state_msg(sim.snapshot())))
        if self._mid_pub is not None and ("midpoint" in due or "boundary" in due):
            sent.append((self._mid_pub, midpoint_msg(sim.midpoint(), stamp_ns)))
        if "markers" in due:
            sim.capture_markers()
        if "markers" in due or "capture" in due:  # frames whose capture delay is over
            sent.extend((self._marker_pub, marker_msg(c.frame, c.stamp_ns))
                        for c in sim.capture.pop(sim.k))
        if self._shape_pub is not None and "shape" in due:
            sent.append((self._shape_pub, shape_markers(chain_shape(sim.chain, sim.kinematics()),
                                                        stamps.from_ns(stamp_ns), WORLD_FRAME)))
        self._republish(sent)
        return sent

    def _on_applied(self, stamp: Any, applied_ns: int, displacement: np.ndarray) -> None:
        """A displacement command took effect (the engine's lock is held)."""
        if self._applied_pub is not None:
            self._applied_pub.publish(command_applied_msg(stamp, applied_ns,
                                                          self.sim.actuator.names, displacement,
                                                          self.get_name()))

    @staticmethod
    def _republish(sent: Sequence[tuple[Any, Any]]) -> None:
        for pub, msg in sent:
            pub.publish(msg)

    # ------------------------------------------------------------------ callbacks
    def _on_command(self, msg: TendonCommand) -> None:
        engine = self.engine
        if isinstance(engine, RealtimeEngine):
            # validated here, handed over without the simulation lock (a busy simulation
            # thread would otherwise delay commands by whole chunks)
            mode = self.sim.actuator.mode
            values = self._parse(msg, mode)
            if values is not None:
                engine.offer(mode, values, msg.header.stamp)
        else:
            assert isinstance(engine, LockstepEngine)
            verdict = engine.offer(msg.header.stamp,
                                   lambda: self._parse(msg, self.sim.actuator.mode))
            if verdict == "future":
                self.get_logger().warning(
                    "lockstep: ignoring a tendon command stamped after the current period "
                    "start (stamp commands with the state's stamp)", throttle_duration_sec=1.0)
        if self._diag_due:  # a rejection: say so at once (outside the lock)
            self._diag_due = False
            self._publish_diagnostics()

    def _on_servo_states(self, msg: JointState) -> None:
        """servo_states source (realtime only): the servos' angles as displacement commands."""
        assert self._coupling is not None and isinstance(self.engine, RealtimeEngine)
        try:
            values = self._coupling.displacements(list(msg.name), list(msg.position))
        except CommandError as exc:
            self._rejected(exc)
        else:
            self.accepted += 1
            self.engine.offer("displacement", values)
        if self._diag_due:
            self._diag_due = False
            self._publish_diagnostics()

    def _parse(self, msg: TendonCommand, mode: str) -> np.ndarray | None:
        """The command's values for ``mode``, or None (rejected: logged, counted, diagnosed)."""
        try:
            values = parse_command(mode, self.sim.actuator.names, list(msg.names),
                                   list(msg.tension), list(msg.displacement))
        except CommandError as exc:
            self._rejected(exc)
            return None
        self.accepted += 1
        return values

    def _rejected(self, exc: CommandError) -> None:
        self.rejected += 1
        self.last_rejection = str(exc)
        now = time.monotonic()
        # each reason at most once a second (alternating malformed inputs must not flood)
        if now - self._logged_at.get(self.last_rejection, -math.inf) > 1.0:
            if len(self._logged_at) > 100:  # a stream of ever new reasons: forget the old
                self._logged_at.clear()
            self._logged_at[self.last_rejection] = now
            self.get_logger().error(f"rejected tendon command: {exc}; keeping the "
                                    "last valid command")
        if now - self._last_diag > _DIAG_MIN_INTERVAL:
            self._diag_due = True

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        t = self.engine.reset()
        response.success = True
        response.message = f"reset to the zero-tension equilibrium at t = {t:.6f} s"
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response
                  ) -> SetBool.Response:
        t = self.engine.set_paused(bool(request.data))
        response.success = True
        response.message = f"{'paused' if request.data else 'running'} at t = {t:.6f} s"
        self.get_logger().info(response.message)
        return response

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for prm in params:
            if prm.name == "use_sim_time":
                if prm.value:
                    return self._refuse_parameter("use_sim_time: the simulator is the clock")
                continue
            if is_ros_own(prm.name) or not SCHEMA[prm.name].dynamic:
                continue  # rclpy refuses read-only ones (their refusal is counted already)
            if prm.name == "actuation_mode":
                if prm.value not in MODES:
                    return self._refuse_parameter(f"actuation_mode: unknown mode "
                                                  f"{prm.value!r}, expected one of "
                                                  f"{list(MODES)}")
                if self._coupling is not None and prm.value != "displacement":
                    return self._refuse_parameter("actuation_mode: the servo_states source "
                                                  "needs displacement mode")
            changes[prm.name] = prm.value
        if "marker_occlusion_probability" in changes or "occluded_markers" in changes:
            current = {n: self.get_parameter(n).value
                       for n in ("marker_occlusion_probability", "occluded_markers")}
            current.update(changes)
            try:
                with self.engine.lock:
                    self.sim.markers.set_occlusion(
                        float(current["marker_occlusion_probability"]),
                        occluded_names(str(current["occluded_markers"])))
            except MarkerConfigError as exc:
                return self._refuse_parameter(str(exc))
            self.get_logger().info(
                f"marker occlusion now p = {current['marker_occlusion_probability']}, always "
                f"occluded: {current['occluded_markers'] or 'none'}")
        if "actuation_mode" in changes:
            with self.engine.lock:
                self.sim.set_actuation_mode(changes["actuation_mode"])
            self.get_logger().info(f"actuation mode now {changes['actuation_mode']}")
        return SetParametersResult(successful=True)

    def _refuse_parameter(self, reason: str) -> SetParametersResult:
        self.param_rejections += 1
        self.last_rejection = reason
        self.get_logger().error(f"refused parameter change: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        self._last_diag = now
        engine = self.engine
        with engine.lock:
            sim = self.sim
            p = self.params
            fig = engine.figures(now)
            rtf = fig.real_time_factor
            st = DiagnosticStatus()
            st.name = f"{self.get_fully_qualified_name()}: simulation"
            st.hardware_id = "simulated rig"
            late = (not self._lockstep and not engine.paused and rtf is not None
                    and rtf < 0.95 * p.real_time_factor)
            if sim.diverged:
                st.level, st.message = DiagnosticStatus.ERROR, sim.diverged
            elif self.rejected or self.param_rejections:
                st.level = DiagnosticStatus.WARN
                st.message = f"rejected commands: {self.rejected}; last: {self.last_rejection}"
            elif late:
                st.level = DiagnosticStatus.WARN
                st.message = f"behind real time (RTF {rtf:.3f})"
            else:
                st.level = DiagnosticStatus.OK
                st.message = "paused" if engine.paused else "running"
            st.values = [
                kv("timing_mode", p.timing_mode),
                kv("actuation_mode", sim.actuator.mode),
                kv("paused", engine.paused),
                kv("sim_time", f"{sim.t:.6f}"),
                kv("steps", sim.k),
                kv("real_time_factor", _fmt(rtf)),
                kv("real_time_factor_total", _fmt(fig.real_time_factor_total)),
                kv("overruns", fig.overruns),
                kv("slips", fig.slips),
                kv("lag_ms", f"{1e3 * fig.lag:.3f}"),
                kv("max_lag_ms", f"{1e3 * fig.max_lag:.3f}"),
                kv("commands_accepted", self.accepted),
                kv("commands_rejected", self.rejected),
                kv("commands_ignored", engine.ignored),
                kv("commands_applied", engine.applied),
                kv("parameter_rejections", self.param_rejections),
                kv("last_rejection", self.last_rejection or "none"),
                kv("lockstep_periods", fig.periods),
                kv("lockstep_waiting", fig.waiting),
                kv("lockstep_resends", fig.resends),
                kv("tension", sim.actuator.tensions(sim.q, sim.qd).round(6).tolist()),
                kv("diverged", sim.diverged or "no"),
            ]
            arr = DiagnosticArray()
            stamps.set_ns(arr.header.stamp, sim.stamp_ns)
            arr.status = [st]
        self._diag_pub.publish(arr)


#: the executable (main) and a ccr_container's way to run this node
PROGRAM = NodeProgram("ccr_sim_node", SimNode,
                      config_errors=(MarkerConfigError, SystemConfigError, ValueError,
                                     FileNotFoundError))


def main(argv: list[str] | None = None) -> int:
    return PROGRAM.main(argv)


if __name__ == "__main__":
    sys.exit(main())
