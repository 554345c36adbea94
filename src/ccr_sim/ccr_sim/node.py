"""``ccr_sim_node``: the simulated rig as a ROS 2 node (thin shell around simulation.py).

Publishes /clock (rosgraph_msgs/Clock, the graph's sim time), /ccr/plant_state (ground
truth), /ccr/vicon/markers (simulated Vicon frames) and, with ``publish_midpoint``, the true
midpoint on /ccr/midpoint (perfect sensing), the true shape on /ccr/shape
(visualization_msgs/MarkerArray of the backbone curves, ccr_common.shape_markers) at
``shape_rate`` Hz of sim time (in lockstep only with ``shape_in_lockstep``); /diagnostics
once per ``diagnostics_period`` of wall time and at once when a command is rejected.
Subscribes /ccr/tendon_command.
Services: ``~/reset`` (std_srvs/Trigger: back to the zero-tension equilibrium at rest, sim time
goes on) and ``~/pause`` (std_srvs/SetBool: true pauses, false resumes).

Threads. Realtime: the executor (main thread) runs the callbacks; one simulation thread steps
the plant and publishes. A command is validated in its callback and handed over through a
mailbox; the simulation thread applies the newest one at its next output event (within ~1 ms
of sim time with the default clock_rate), so commands never wait for the simulation lock.
Services take the lock, which the simulation thread holds for at most ``max_chunk`` sim seconds
at a time. The GIL switch interval is lowered to 1 ms so a busy simulation thread cannot delay
callbacks by 5 ms. Lockstep: no simulation thread; the callback of the matching command runs the
period and publishes the next boundary itself (one thread hand-over less per period), and a
steady timer re-sends a boundary that waits.
The simulator's own clock is wall time; it never follows /clock (it is /clock).
Run: ``ccr_sim_node --ros-args --params-file src/ccr_sim/config/sim.yaml [-p key:=value]``.
"""

from __future__ import annotations

import math
import sys
import threading
import time
import traceback
from collections import deque
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray as ShapeMarkers

from ccr_common import node as ccr_node
from ccr_common import qos, topics
from ccr_common.fields import float_array
from ccr_common.params import ParameterError, is_ros_own
from ccr_common.runner import NodeProgram
from ccr_common.shape_markers import shape_markers
from ccr_model.backbone import chain_shape
from ccr_model.config import SystemConfigError
from ccr_msgs.msg import MarkerArray, PlantState, TendonCommand

from .actuation import MODES, CommandError, parse_command
from .markers import MarkerConfigError
from .simulation import (
    NODE_NAME,
    SCHEMA,
    LockstepGate,
    Pacer,
    PlantSnapshot,
    RtfMeter,
    SimParams,
    Simulation,
    occluded_names,
)

WORLD_FRAME = "world"
VICON_FRAME = "vicon"
RESET_SERVICE = "~/reset"
PAUSE_SERVICE = "~/pause"
_DIAG_MIN_INTERVAL = 0.1  # s between rejection-triggered diagnostics


def stamp_of(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def ns_of(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _kv(key: str, value: object) -> KeyValue:
    return KeyValue(key=key, value=str(value))


def _fmt(value: float | None) -> str:
    return "none" if value is None else f"{value:.4f}"


def plant_state_msg(snap: PlantSnapshot) -> PlantState:
    msg = PlantState()
    msg.header.stamp = stamp_of(snap.stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.q = float_array(snap.q)
    msg.qdot = float_array(snap.qd)
    x, y, z = snap.midpoint.tolist()
    msg.midpoint = Point(x=x, y=y, z=z)
    msg.constraint_error = snap.constraint_error
    msg.kinetic_energy = float(snap.kinetic_energy)
    msg.potential_energy = float(snap.potential_energy)
    msg.tension = float_array(snap.tension)
    return msg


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
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._paused = p.start_paused
        self._lockstep = p.timing_mode == "lockstep"
        self._gate = LockstepGate()
        self._pacer = Pacer(self.sim.dt, p.real_time_factor, p.overrun_tolerance, p.max_lag)
        self._meter = RtfMeter()
        self._boundary: list[tuple[Any, Any]] = []  # lockstep: messages of the last boundary
        self._boundary_wall = 0.0
        self._first_boundary_due = False  # lockstep, started paused: t = 0 not sent yet
        self.accepted = 0
        self.rejected = 0
        self.ignored = 0
        self.resends = 0
        self.periods = 0
        self._logged_at: dict[str, float] = {}  # rejection reason -> when last logged
        self._mailbox: deque[tuple[str, Any]] = deque()
        self._diag_due = False
        self._diverged_logged = False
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
        self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        self.create_service(SetBool, PAUSE_SERVICE, self._on_pause)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(p.diagnostics_period, self._on_diag_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ------------------------------------------------------------------ lifecycle (run_node)
    def on_start(self) -> None:
        mid0 = self.sim.midpoint().round(5)  # before the simulation thread owns the state
        if self._lockstep:
            self._start_lockstep()
        else:
            # the simulation thread paces itself to the ms: it must not wait Python's default
            # 5 ms for the GIL while the executor's thread runs (lockstep has no such thread)
            sys.setswitchinterval(0.001)
            self._thread = threading.Thread(target=self._run_guarded,
                                            args=(self._realtime_loop,), name="ccr_sim",
                                            daemon=True)
            self._thread.start()
        p = self.params
        self.get_logger().info(
            f"ready: timing_mode={p.timing_mode} actuation_mode={self.sim.actuator.mode} "
            f"dt={self.sim.dt:g} s control_period={p.control_period:g} s "
            f"plant_state_rate={p.plant_state_rate:g} Hz marker_rate={p.marker_rate:g} Hz "
            f"shape_rate={p.shape_rate if p.publishes_shape else 0:g} Hz "
            f"publish_midpoint={p.publish_midpoint} midpoint0={mid0}"
            + (" (paused: call ~/pause with false to start)" if p.start_paused else ""))

    def on_close(self, _signum: int | None = None) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _run_guarded(self, loop) -> None:
        try:
            loop()
        except Exception:  # noqa: BLE001 - a dying sim thread must not leave a silent node
            if self._stop.is_set() or not rclpy.ok():
                return
            self.get_logger().fatal("simulation thread failed:\n" + traceback.format_exc())
            rclpy.try_shutdown()

    # ------------------------------------------------------------------ publishing
    def _publish_due(self, due: frozenset[str]) -> list[tuple[Any, Any]]:
        """Publish the outputs due at the current step; returns what was sent."""
        if not due:
            return []
        sim = self.sim
        stamp = stamp_of(sim.t_ns)
        sent: list[tuple[Any, Any]] = []
        # realtime: /clock with every output (each is due on the clock's grid or between its
        # ticks); lockstep: only on its own rate, the stamps carry the time
        if "clock" in due or not self._lockstep:
            clock = ClockMsg()
            clock.clock = stamp
            sent.append((self._clock_pub, clock))
        if "plant_state" in due or "boundary" in due:
            sent.append((self._state_pub, plant_state_msg(sim.snapshot())))
        if self._mid_pub is not None and ("midpoint" in due or "boundary" in due):
            mid = PointStamped()
            mid.header.stamp = stamp
            mid.header.frame_id = WORLD_FRAME
            x, y, z = sim.midpoint().tolist()
            mid.point = Point(x=x, y=y, z=z)
            sent.append((self._mid_pub, mid))
        if "markers" in due:
            frame = sim.marker_frame()
            msg = MarkerArray()
            msg.header.stamp = stamp
            msg.header.frame_id = VICON_FRAME
            msg.names = list(frame.names)
            msg.positions = [Point(x=a, y=b, z=c) for a, b, c in frame.positions.tolist()]
            msg.occluded = frame.occluded.tolist()
            msg.frame_number = frame.frame_number
            sent.append((self._marker_pub, msg))
        if self._shape_pub is not None and "shape" in due:
            sent.append((self._shape_pub, shape_markers(chain_shape(sim.kinematics()), stamp,
                                                        WORLD_FRAME)))
        for pub, msg in sent:
            pub.publish(msg)
        return sent

    def _check_diverged(self) -> None:
        if self.sim.diverged and not self._diverged_logged:
            self._diverged_logged = True
            self.get_logger().error(f"{self.sim.diverged}; simulation halted, call "
                                    f"{self.get_fully_qualified_name()}/reset")

    # ------------------------------------------------------------------ lockstep
    def _start_lockstep(self) -> None:
        with self._cond:
            # started paused: the first boundary (t = 0) goes out at ~/pause false. Sent now,
            # it would be answered now, before whoever unpauses has seen the graph wired (a
            # recorder not yet matched to the controller lost the run's first update)
            self._first_boundary_due = True
            if not self._paused:
                self._resume_lockstep()
        resend = self.params.lockstep_resend_period
        self.create_timer(min(0.05, resend / 2.0), self._on_resend_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _resume_lockstep(self) -> None:
        """Run on (caller holds the lock): the first boundary if it is still due, then the
        period whose command came while paused."""
        self._meter.start(time.monotonic(), self.sim.t)
        if self._first_boundary_due:
            self._first_boundary_due = False
            self._open_boundary(self._publish_due(self.sim.pop_due()))
        self._run_period()

    def _on_resend_timer(self) -> None:
        """Re-send a boundary that has waited lockstep_resend_period (for late joiners)."""
        with self._cond:
            now = time.monotonic()
            if (self._gate.matched or self._paused or self.sim.diverged
                    or now - self._boundary_wall <= self.params.lockstep_resend_period):
                return
            for pub, msg in self._boundary:
                pub.publish(msg)
            self._boundary_wall = now
            self.resends += 1

    def _run_period(self) -> None:
        """If the period's command is in and the sim may run: its N steps and the next
        boundary (caller holds the lock)."""
        if self._stop.is_set() or not self._ready():
            return
        sim = self.sim
        steps = self.params.period_steps
        target = (sim.k // steps + 1) * steps  # the next boundary on the grid
        while sim.k < target and not sim.diverged:
            sim.advance(target - sim.k)
            due = sim.pop_due()
            sent = self._publish_due(due)
            if "boundary" in due:
                self.periods += 1
                self._open_boundary(sent)
        self._check_diverged()

    def _ready(self) -> bool:
        return self._gate.matched and not self._paused and not self.sim.diverged

    def _open_boundary(self, sent: list[tuple[Any, Any]]) -> None:
        self._boundary = sent
        self._boundary_wall = time.monotonic()
        self._gate.open(self.sim.t_ns)

    # ------------------------------------------------------------------ realtime
    def _realtime_loop(self) -> None:
        sim = self.sim
        pacer = self._pacer
        chunk = max(1, round(self.params.max_chunk / sim.dt))
        with self._cond:
            self._publish_due(sim.pop_due())
        running = False
        while not self._stop.is_set():
            if self._paused or sim.diverged:
                with self._cond:
                    if running:
                        self._meter.stop(time.monotonic(), sim.t)
                        running = False
                    self._cond.wait(timeout=0.05)
                continue
            now = time.monotonic()
            if not running:
                with self._cond:
                    pacer.anchor(now, sim.k)
                    self._meter.start(now, sim.t)
                running = True
            target = pacer.target(now)
            if target <= sim.k:
                time.sleep(min(0.002, max(0.0, pacer.wall_of(sim.k + 1) - now)))
                continue
            with self._cond:
                end = sim.k + min(target - sim.k, chunk)
                while sim.k < end and not sim.diverged and not self._paused:
                    if self._mailbox:
                        self._apply_mailbox()
                    sim.advance(end - sim.k)
                    self._publish_due(sim.pop_due())
                pacer.account(time.monotonic(), sim.k)
                self._check_diverged()

    # ------------------------------------------------------------------ callbacks
    def _on_command(self, msg: TendonCommand) -> None:
        if not self._lockstep:
            # realtime: validate here, hand over without the simulation lock (a busy simulation
            # thread would otherwise delay commands by whole chunks); the loop applies the
            # newest one at its next output event, at most ~1 ms of sim time later
            mode = self.sim.actuator.mode
            values = self._parse(msg, mode)
            if values is not None:
                self._mailbox.append((mode, values))
        else:
            self._lockstep_command(msg)
        if self._diag_due:  # a rejection: say so at once (outside the lock)
            self._diag_due = False
            self._publish_diagnostics()

    def _on_servo_states(self, msg: JointState) -> None:
        """servo_states source (realtime only): the servos' angles as displacement commands."""
        assert self._coupling is not None
        try:
            values = self._coupling.displacements(list(msg.name), list(msg.position))
        except CommandError as exc:
            self._rejected(exc)
        else:
            self.accepted += 1
            self._mailbox.append(("displacement", values))
        if self._diag_due:
            self._diag_due = False
            self._publish_diagnostics()

    def _lockstep_command(self, msg: TendonCommand) -> None:
        with self._cond:
            verdict = self._gate.offer(ns_of(msg.header.stamp))
            if verdict != "match":
                self.ignored += 1
                if verdict == "future":
                    self.get_logger().warning(
                        "lockstep: ignoring a tendon command stamped after the current "
                        "period start (stamp commands with the state's stamp)",
                        throttle_duration_sec=1.0)
                return
            values = self._parse(msg, self.sim.actuator.mode)
            if values is not None:
                self.sim.actuator.hold(values)
            self._gate.accept()
            self._run_period()

    def _parse(self, msg: TendonCommand, mode: str):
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

    def _apply_mailbox(self) -> None:
        """Realtime: hold the newest command handed over by the executor (sim thread, locked)."""
        newest = None
        while self._mailbox:
            newest = self._mailbox.popleft()
        if newest is not None:
            mode, values = newest
            if mode == self.sim.actuator.mode:
                self.sim.actuator.hold(values)
            else:  # parsed for the mode before a switch: its numbers mean something else
                self.ignored += 1

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        with self._cond:
            self.sim.reset()
            self._diverged_logged = False
            if self._lockstep and not self._first_boundary_due:
                # Re-send the period start with the reset state, same stamp. The gate is left
                # as it is: a command already matched for this stamp stays matched (and the
                # period runs from the reset state with zero tension), otherwise the
                # controller's answer to either message matches. No controller can stall.
                self._boundary = self._publish_due(frozenset({"boundary"}))
                self._boundary_wall = time.monotonic()
                self._run_period()  # a command matched before the reset: the period runs
            self._cond.notify_all()
            t = self.sim.t
        response.success = True
        response.message = f"reset to the zero-tension equilibrium at t = {t:.6f} s"
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response
                  ) -> SetBool.Response:
        with self._cond:
            self._paused = bool(request.data)
            if self._lockstep:
                if self._paused:
                    self._meter.stop(time.monotonic(), self.sim.t)
                else:
                    self._resume_lockstep()
            self._cond.notify_all()
            t = self.sim.t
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
                with self._cond:
                    self.sim.markers.set_occlusion(
                        float(current["marker_occlusion_probability"]),
                        occluded_names(str(current["occluded_markers"])))
            except MarkerConfigError as exc:
                return self._refuse_parameter(str(exc))
            self.get_logger().info(
                f"marker occlusion now p = {current['marker_occlusion_probability']}, always "
                f"occluded: {current['occluded_markers'] or 'none'}")
        if "actuation_mode" in changes:
            with self._cond:
                self.sim.set_actuation_mode(changes["actuation_mode"])
            self.get_logger().info(f"actuation mode now {changes['actuation_mode']}")
        return SetParametersResult(successful=True)

    def _refuse_parameter(self, reason: str) -> SetParametersResult:
        self.param_rejections += 1
        self.last_rejection = reason
        self.get_logger().error(f"refused parameter change: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    # ------------------------------------------------------------------ diagnostics
    def _on_diag_timer(self) -> None:
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        self._last_diag = now
        with self._cond:
            sim = self.sim
            p = self.params
            rtf = self._meter.window(now, sim.t)
            rtf_total = self._meter.total(now, sim.t)
            st = DiagnosticStatus()
            st.name = f"{self.get_fully_qualified_name()}: simulation"
            st.hardware_id = "simulated rig"
            late = (not self._lockstep and not self._paused and rtf is not None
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
                st.message = "paused" if self._paused else "running"
            st.values = [
                _kv("timing_mode", p.timing_mode),
                _kv("actuation_mode", sim.actuator.mode),
                _kv("paused", self._paused),
                _kv("sim_time", f"{sim.t:.6f}"),
                _kv("steps", sim.k),
                _kv("real_time_factor", _fmt(rtf)),
                _kv("real_time_factor_total", _fmt(rtf_total)),
                _kv("overruns", self._pacer.overruns),
                _kv("slips", self._pacer.slips),
                _kv("lag_ms", f"{1e3 * self._pacer.lag:.3f}"),
                _kv("max_lag_ms", f"{1e3 * self._pacer.max_lag_seen:.3f}"),
                _kv("commands_accepted", self.accepted),
                _kv("commands_rejected", self.rejected),
                _kv("commands_ignored", self.ignored),
                _kv("parameter_rejections", self.param_rejections),
                _kv("last_rejection", self.last_rejection or "none"),
                _kv("lockstep_periods", self.periods),
                _kv("lockstep_waiting", self._lockstep and not self._gate.matched),
                _kv("lockstep_resends", self.resends),
                _kv("tension", sim.actuator.tensions(sim.q, sim.qd).round(6).tolist()),
                _kv("diverged", sim.diverged or "no"),
            ]
            arr = DiagnosticArray()
            arr.header.stamp = stamp_of(sim.t_ns)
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
