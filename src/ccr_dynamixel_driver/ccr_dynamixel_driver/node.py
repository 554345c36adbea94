"""``ccr_dynamixel_driver_node``: the AX-12A driver as a lifecycle node, a thin TendonDriver shell.

Subscribes ccr/tendon_command (ccr_msgs/TendonCommand, uses ``displacement``; keep-last 1,
reliable: only the newest command is ever taken), publishes ccr/motor_states
(sensor_msgs/JointState: position = motor angle from zero in rad, in the tendon's sign
convention so that S = position * shaft radius; velocity in rad/s; effort = present load as a
signed fraction of max torque, the AX-12A's only load figure), ccr/command_applied
(ccr_msgs/CommandApplied, after the bus write of each fresh command) and /diagnostics.

A fresh command (command_timing.py: stamped after the last one taken and, with
``check_stamp_age``, within command_timeout of this node's clock) is written to the bus in its
callback, one SYNC_WRITE and no read; the timer (``rate``) does the holds, the feedback reads,
the timeouts, torque off and on again and the reconnects. One thread (the executor's) runs the
callbacks, the timer and the transitions, so only it touches the port. More than one
publisher matched on the command topic is a fault (publisher_guard.py): no command applies
while it lasts. Command ages (hold, torque off) are measured on the monotonic clock from each
command's receipt.

The node starts unconfigured; the standard lifecycle services (``<node>/change_state``,
``<node>/get_state``) move it:

- configure: open the port, ping every id and check its model, torque off; report on
  /diagnostics; a failure leaves it unconfigured with the port closed (nothing written
  unless every id answered with the right model);
- activate: write the start-up configuration, torque on, command and publish motor states
  (a failure turns torque off again and stays inactive, or is an error as below when a
  servo cannot confirm it);
- deactivate: torque off on every servo, port kept open (an unconfirmed torque off is an
  error: on_error retries it for ERROR_RELEASE_WINDOW s with the port reopened, then closes
  the port and leaves the node unconfigured);
- cleanup: close the port; shutdown (from any state): torque off where it was on, close,
  and the process ends.

SIGINT, SIGTERM (after the callback in progress) or an exception in a callback end the spin;
then the shutdown transition runs (torque off, port closed). ``--autostart`` (before
``--ros-args``) runs configure and activate at start-up, exiting 1 if either fails.
"""

from __future__ import annotations

import functools
import signal
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState

from ccr_common import node as ccr_node
from ccr_common import qos, stamps, topics
from ccr_common.diagnostics import UpdateStats, kv
from ccr_common.runner import StartError, run_node
from ccr_dynamixel_driver.bus import BusLostError
from ccr_dynamixel_driver.bus_machine import (
    Applied,
    CommandError,
    CycleReport,
    DriverState,
    StartupError,
    TendonDriver,
)
from ccr_dynamixel_driver.command_timing import SkippedInputs, Verdict
from ccr_dynamixel_driver.config import NODE_NAME, SCHEMA, DriverConfig
from ccr_dynamixel_driver.publisher_guard import PublisherGuard
from ccr_dynamixel_driver.reports import bus_status, command_applied, joint_state, servo_status
from ccr_msgs.msg import CommandApplied, TendonCommand

AUTOSTART_FLAG = "--autostart"
DIAGNOSTICS_MAX_RATE = 5.0  # Hz, plus an immediate message whenever a level changes
SPIN_TIMEOUT = 0.05  # s: bounds how long a signal waits for the loop to notice it
#: s that on_error keeps retrying an unconfirmed torque off (a USB adapter re-enumerating
#: after a glitch comes back within about a second)
ERROR_RELEASE_WINDOW = 3.0
ERROR_RELEASE_RETRY = 0.1  # s between those tries

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


def _transition(method: Callable[[DriverNode, LifecycleState], TransitionCallbackReturn]
                ) -> Callable[[DriverNode, LifecycleState], TransitionCallbackReturn]:
    """An exception in a transition is an ERROR (so on_error runs), logged with its traceback
    (rclpy turns it into ERROR without a word)."""
    @functools.wraps(method)
    def wrapper(self: DriverNode, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            return method(self, state)
        except Exception:  # noqa: BLE001 - reported, then handled by on_error
            self._say(f"{method.__name__} failed:\n{traceback.format_exc()}", error=True)
            return ERROR
    return wrapper


class DriverNode(LifecycleNode):
    def __init__(self, autostart: bool = False) -> None:
        super().__init__(NODE_NAME)
        self.config: DriverConfig = ccr_node.declare(self, SCHEMA, DriverConfig.from_mapping)
        self.autostart = autostart
        self.driver: TendonDriver | None = None  # exists from configure to cleanup/shutdown
        self.failure = ""  # why the last transition failed (for --autostart's exit message)
        self._motor_pub = self.create_lifecycle_publisher(JointState, topics.MOTOR_STATES,
                                                          qos.reliable())
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.reliable())
        self._applied_pub = self.create_publisher(CommandApplied, topics.COMMAND_APPLIED,
                                                  qos.reliable())
        sub = self.create_subscription(TendonCommand, topics.TENDON_COMMAND, self._on_command,
                                       qos.newest_command())
        self._guard = PublisherGuard(self, sub, self._hold_now, self._say)
        self._skipped = SkippedInputs()
        self._cycle_stats = UpdateStats(deadline=1.0 / self.config.rate)
        self._latency = UpdateStats()  # receipt to bus write of the fresh commands
        self._diag_every = max(1, round(self.config.rate / DIAGNOSTICS_MAX_RATE))
        self._last_levels: tuple[bytes, ...] = ()
        self._timer = None
        self._active = False

    def _say(self, message: str, error: bool = False) -> None:
        # two call sites: rclpy refuses a second severity from one logging line
        if error:
            self.get_logger().error(message)
        else:
            self.get_logger().info(message)

    # ------------------------------------------------------------------ callbacks
    def _on_command(self, msg: TendonCommand, info: dict[str, Any]) -> None:
        receipt = time.monotonic()
        clock_ns = self.get_clock().now().nanoseconds
        if not self._active or self.driver is None:
            return  # only an active driver commands; an old command must not wait for it
        several = self._guard.check()
        if several:
            self._skipped.reset()  # the writers' sequence numbers mix
        else:
            self._cycle_stats.skipped(self._skipped.note(info.get("publication_sequence_number")))
        try:
            ordered = self.driver.parse_command(list(msg.displacement), list(msg.names))
        except CommandError as exc:
            self.get_logger().warning(f"ignoring tendon command: {exc}",
                                      throttle_duration_sec=1.0)
            return
        if several:
            self._guard.refused += 1
            return
        offer = self.driver.offer_command(ordered, stamps.to_ns(msg.header.stamp), clock_ns,
                                          now=receipt)
        if offer.applied is not None:
            self._publish_applied(offer.applied)
        elif offer.verdict is Verdict.REPEATED:
            self.get_logger().info("refusing tendon commands stamped no later than the last "
                                   "one taken (a re-sent or resent command)",
                                   throttle_duration_sec=5.0)
        elif offer.verdict is not Verdict.FRESH:
            age = (clock_ns - stamps.to_ns(msg.header.stamp)) * 1e-9
            self.get_logger().warning(
                f"refusing a tendon command stamped {abs(age):.3f} s "
                f"{'before' if age > 0 else 'after'} this node's clock (command_timeout "
                f"{self.config.command_timeout:g} s; check_stamp_age)",
                throttle_duration_sec=1.0)

    def _hold_now(self) -> None:
        if self.driver is not None:
            self.driver.hold_now()

    def _publish_applied(self, applied: Applied) -> None:
        self._applied_pub.publish(command_applied(applied, self.config,
                                                  self.get_fully_qualified_name()))
        self._latency.record(applied.latency)

    def _on_timer(self) -> None:
        if self.driver is None:
            return
        if self._active:
            self._guard.check(refresh=True)
        # inactive: IDLE, so cycle() reports without bus traffic
        report = self.driver.cycle()
        if report.applied is not None:
            self._publish_applied(report.applied)
        if self._active and report.state is DriverState.RUNNING:
            self._cycle_stats.record(report.duration)
            js = joint_state(report, self.config)
            js.header.stamp = self.get_clock().now().to_msg()
            self._motor_pub.publish(js)
        self._publish_diagnostics(report)

    def _publish_diagnostics(self, report: CycleReport, force: bool = False,
                             level: bytes | None = None) -> None:
        assert self.driver is not None
        me = self.get_fully_qualified_name()  # tells rigs apart on the global /diagnostics
        statuses = [bus_status(report, self.driver, self._cycle_stats, self._latency,
                               self._guard if self._active else None, me)] + [
            servo_status(s, report, self.config.port, me) for s in report.servos]
        if level is not None:
            statuses[0].level = level
        levels = tuple(bytes(st.level) for st in statuses)
        if force or levels != self._last_levels or report.cycle_index % self._diag_every == 0:
            self._last_levels = levels
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            arr.status = statuses
            self._diag_pub.publish(arr)

    def _report_now(self, level: bytes | None = None) -> None:
        if self.driver is not None:
            report = self.driver.cycle()
            if report.applied is not None:
                self._publish_applied(report.applied)
            self._publish_diagnostics(report, force=True, level=level)

    # ------------------------------------------------------------------ transitions
    @_transition
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        driver = TendonDriver(self.config, log=self.get_logger().info,
                              stamp_clock=lambda: self.get_clock().now().nanoseconds)
        try:
            driver.connect()
        except (StartupError, BusLostError) as exc:  # at most a torque off was written
            driver.bus.close()
            self.failure = str(exc)
            self._say(f"configure failed: {exc}", error=True)
            self._report_failure(driver, f"configure failed: {exc}")
            return FAILURE
        self.driver = driver
        self._timer = self.create_timer(1.0 / self.config.rate, self._on_timer)
        self._report_now()
        return SUCCESS

    @_transition
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self.driver is not None
        try:
            self.driver.engage()
        except (StartupError, BusLostError) as exc:
            self.failure = str(exc)
            self._say(f"activate failed: {exc}; turning torque off again", error=True)
            results = self.driver.release()
            self._report_now(DiagnosticStatus.ERROR)
            return FAILURE if all(r == "ok" for r in results.values()) else ERROR
        self._active = True
        return super().on_activate(state)  # enables the motor_states publisher

    @_transition
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self.driver is not None
        self._active = False
        super().on_deactivate(state)
        results = self.driver.release()
        self._report_now()
        if any(r != "ok" for r in results.values()):
            self.failure = f"torque off not confirmed: {results}"
            return ERROR
        return SUCCESS

    @_transition
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close_driver()
        return SUCCESS

    @_transition
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_commanding(state)
        self._close_driver()
        return SUCCESS

    def _stop_commanding(self, state: LifecycleState) -> None:
        self._active = False
        self._motor_pub.on_deactivate(state)  # shutdown and error may leave active directly

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Torque off (retried with the port reopened), close the port: unconfigured."""
        try:
            self._stop_commanding(state)
            super().on_error(state)
            if self.driver is not None:
                results = self.driver.release()
                deadline = time.monotonic() + ERROR_RELEASE_WINDOW
                log, self.driver.log = self.driver.log, lambda _m: None  # one line at the end
                try:
                    while (any(r != "ok" for r in results.values())
                           and time.monotonic() < deadline):
                        time.sleep(ERROR_RELEASE_RETRY)
                        self.driver.bus.close()  # a replugged adapter is a new device
                        results = self.driver.release()
                finally:
                    self.driver.log = log
                confirmed = all(r == "ok" for r in results.values())
                self._report_now(DiagnosticStatus.ERROR)
                self._say(f"error in transition from {state.label}: torque off "
                          f"{'confirmed' if confirmed else 'NOT confirmed'} {results}; "
                          "closing the port (unconfigured: configure to retry)", error=True)
        except Exception:  # noqa: BLE001 - whatever happened, close the port below
            _stderr_log(f"on_error:\n{traceback.format_exc()}")
        self._close_driver()
        return SUCCESS

    def _close_driver(self) -> None:
        """Torque off where it was on, close the port, stop cycling."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        if self.driver is not None:
            results = self.driver.shutdown()
            unconfirmed = any(r not in ("ok", "never configured") for r in results.values())
            self._report_now(DiagnosticStatus.ERROR if unconfirmed else None)
            self.driver = None

    def _report_failure(self, driver: TendonDriver, message: str) -> None:
        me = self.get_fully_qualified_name()
        st = DiagnosticStatus(name=f"{me}: bus", hardware_id=self.config.port,
                              level=DiagnosticStatus.ERROR, message=message)
        statuses = [st] + [
            DiagnosticStatus(name=f"{me}: {s.tendon} (id {s.servo_id})",
                             hardware_id=f"dynamixel id {s.servo_id} on {self.config.port}",
                             level=DiagnosticStatus.ERROR, message="not configured",
                             values=[kv("model_number", s.model_number)])
            for s in driver.servos]
        arr = DiagnosticArray(status=statuses)
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    # ------------------------------------------------------------------ run_node hooks
    def on_start(self) -> None:
        if not self.autostart:
            self._say("unconfigured; waiting for the configure transition "
                      f"(ros2 lifecycle set {self.get_fully_qualified_name()} configure)")
            return
        for trigger, goal in ((self.trigger_configure, "inactive"),
                              (self.trigger_activate, "active")):
            trigger()
            if self.lifecycle_state() != goal:
                raise StartError(self.failure or f"{trigger.__name__} did not reach {goal}")

    def finished(self) -> bool:
        """A finalized node has nothing left to do: the process ends (exit status 0)."""
        return self.lifecycle_state() == "finalized"

    def lifecycle_state(self) -> str:
        """The primary state's label (rclpy has no public accessor for it)."""
        return self._state_machine.current_state[1]  # noqa: SLF001

    def on_close(self, signum: int | None) -> None:
        """The shutdown transition (torque off, port closed), whatever ended the node."""
        if signum is not None:
            _stderr_log(f"{signal.Signals(signum).name} received")
        if self.driver is not None:
            self.driver.log = _stderr_log
        if self.lifecycle_state() in ("unconfigured", "inactive", "active"):
            self.trigger_shutdown()
        self._close_driver()  # no-op after the transition; the last resort otherwise


def _stderr_log(message: str) -> None:
    print(f"{NODE_NAME}: {message}", file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    # SIGINT/SIGTERM end the spin after the callback in progress (run_node's stop flag);
    # any failure still runs the shutdown transition (on_close)
    args = list(sys.argv[1:] if argv is None else argv)
    ros_at = args.index("--ros-args") if "--ros-args" in args else len(args)
    autostart = AUTOSTART_FLAG in args[:ros_at]
    if autostart:
        args.remove(AUTOSTART_FLAG)
    return run_node("ccr_dynamixel_driver_node", lambda: DriverNode(autostart), args,
                    spin_period=SPIN_TIMEOUT)


if __name__ == "__main__":
    sys.exit(main())
