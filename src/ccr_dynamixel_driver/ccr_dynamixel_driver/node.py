"""``ccr_dynamixel_driver_node``: thin rclpy shell around TendonDriver.

Subscribes ccr/tendon_command (ccr_msgs/TendonCommand, uses ``displacement``), publishes
ccr/motor_states (sensor_msgs/JointState: position = motor angle from zero in rad, in the
tendon's sign convention so that S = position * shaft radius; velocity in rad/s; effort =
present load as a signed fraction of max torque, the AX-12A's only load figure) and
/diagnostics. One thread (the executor's) runs both callbacks, so only it touches the port.
SIGINT, SIGTERM (after the callback in progress) or any exception end the spin; then torque
goes off on every servo and the port is closed. Command ages are measured on the monotonic
clock, never on /clock.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ccr_common import node as ccr_node
from ccr_common import qos, topics
from ccr_common.runner import StartError, run_node
from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus import BusLostError
from ccr_dynamixel_driver.driver import (
    NODE_NAME,
    SCHEMA,
    CommandError,
    CycleReport,
    DriverConfig,
    DriverState,
    ServoStatus,
    StartupError,
    TendonDriver,
)
from ccr_msgs.msg import TendonCommand

DIAGNOSTICS_MAX_RATE = 5.0  # Hz, plus an immediate message whenever a level changes
SPIN_TIMEOUT = 0.05  # s: bounds how long a signal waits for the loop to notice it



def joint_state(report: CycleReport, config: DriverConfig) -> JointState:
    msg = JointState()
    msg.name = list(config.tendons)
    for s in report.servos:
        if s.present_ticks is None:
            msg.position.append(float("nan"))
        else:
            msg.position.append(config.angle_of(s.index, s.present_ticks))
        d = config.directions[s.index]
        msg.velocity.append(d * s.speed_raw * p.RAD_S_PER_SPEED_UNIT)
        msg.effort.append(d * s.load_raw * p.LOAD_FRACTION_PER_UNIT)
    return msg


def _kv(key: str, value: object) -> KeyValue:
    return KeyValue(key=key, value=str(value))


def servo_status(s: ServoStatus, report: CycleReport, port: str,
                 node_name: str = NODE_NAME) -> DiagnosticStatus:
    st = DiagnosticStatus()
    st.name = f"{node_name}: {s.tendon} (id {s.servo_id})"
    st.hardware_id = f"dynamixel AX-12A id {s.servo_id} on {port}"
    command_bits = s.last_error & ~p.HARDWARE_ALARM_BITS
    if s.faulted:
        st.level = DiagnosticStatus.ERROR
        st.message = (f"alarm {', '.join(p.decode_error_bits(s.alarm_bits))}: "
                      "servo no longer commanded")
    elif report.state is not DriverState.RUNNING:
        st.level = DiagnosticStatus.ERROR
        st.message = f"bus {report.state.value}"
    elif not s.fresh:
        st.level = DiagnosticStatus.WARN
        st.message = "no valid status packet this cycle"
    elif command_bits:
        st.level = DiagnosticStatus.WARN
        st.message = f"status error bits {', '.join(p.decode_error_bits(command_bits))}"
    elif s.clamped:
        st.level = DiagnosticStatus.WARN
        st.message = "goal clamped to the tick limits"
    else:
        st.level = DiagnosticStatus.OK
        st.message = "ok"
    st.values = [
        _kv("error_bits", ",".join(p.decode_error_bits(s.last_error)) or "none"),
        _kv("alarms", ",".join(p.decode_error_bits(s.alarm_bits)) or "none"),
        _kv("faulted", s.faulted),
        _kv("temperature_c", s.temperature_c),
        _kv("voltage_v", s.voltage_v),
        _kv("present_ticks", s.present_ticks),
        _kv("goal_ticks", s.goal_ticks),
        _kv("clamped", s.clamped),
        _kv("clamp_events", s.clamp_events),
        _kv("model_number", s.model_number),
        _kv("reads_ok", s.reads_ok),
        _kv("rx_timeouts", s.rx_timeouts),
        _kv("rx_corrupt", s.rx_corrupt),
        _kv("rx_other", s.rx_other),
        _kv("command_errors", s.command_errors),
    ]
    return st


def bus_status(report: CycleReport, driver: TendonDriver,
               node_name: str = NODE_NAME) -> DiagnosticStatus:
    st = DiagnosticStatus()
    st.name = f"{node_name}: bus"
    st.hardware_id = driver.config.port
    if report.state is not DriverState.RUNNING:
        st.level = DiagnosticStatus.ERROR
    elif report.holding:
        st.level = DiagnosticStatus.WARN
    else:
        st.level = DiagnosticStatus.OK
    st.message = report.message
    age = report.command_age
    st.values = [
        _kv("state", report.state.value),
        _kv("holding", report.holding),
        _kv("command_age_s", "none" if age is None else f"{age:.3f}"),
        _kv("cycle_time_ms", f"{report.duration * 1e3:.3f}"),
        _kv("cycles", report.cycle_index),
        _kv("sync_writes", driver.sync_writes),
        _kv("commands_accepted", driver.commands_accepted),
        _kv("commands_rejected", driver.commands_rejected),
        _kv("bus_losses", driver.bus_losses),
        _kv("reconnects", driver.reconnects),
    ]
    return st


class DriverNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.config: DriverConfig = ccr_node.declare(self, SCHEMA, DriverConfig.from_mapping)
        # started by on_start() once this object exists, so a failing start still shuts down
        self.driver = TendonDriver(self.config, log=self.get_logger().info)
        self._motor_pub = self.create_publisher(JointState, topics.MOTOR_STATES, qos.reliable())
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.reliable())
        self.create_subscription(TendonCommand, topics.TENDON_COMMAND, self._on_command,
                                 qos.reliable())
        self._diag_every = max(1, round(self.config.rate / DIAGNOSTICS_MAX_RATE))
        self._last_levels: tuple[bytes, ...] = ()
        self.create_timer(1.0 / self.config.rate, self._on_timer)

    def _on_command(self, msg: TendonCommand) -> None:
        try:
            self.driver.set_command(list(msg.displacement), list(msg.names))
        except CommandError as exc:
            self.get_logger().warning(f"ignoring tendon command: {exc}",
                                      throttle_duration_sec=1.0)

    def _on_timer(self) -> None:
        report = self.driver.cycle()
        stamp = self.get_clock().now().to_msg()
        if report.state is DriverState.RUNNING:
            js = joint_state(report, self.config)
            js.header.stamp = stamp
            self._motor_pub.publish(js)
        me = self.get_fully_qualified_name()  # tells rigs apart on the global /diagnostics
        statuses = [bus_status(report, self.driver, me)] + [
            servo_status(s, report, self.config.port, me) for s in report.servos]
        levels = tuple(bytes(st.level) for st in statuses)
        if levels != self._last_levels or report.cycle_index % self._diag_every == 0:
            self._last_levels = levels
            arr = DiagnosticArray()
            arr.header.stamp = stamp
            arr.status = statuses
            self._diag_pub.publish(arr)


    # ------------------------------------------------------------------ run_node hooks
    def on_start(self) -> None:
        try:
            self.driver.start()
        except (StartupError, BusLostError) as exc:  # still idle: nothing was commanded
            raise StartError(str(exc)) from None

    def on_close(self, signum: int | None) -> None:
        """Torque off on every servo and close the port, whatever ended the node."""
        if signum is not None:
            _stderr_log(f"{signal.Signals(signum).name} received")
        self.driver.log = _stderr_log
        self.driver.shutdown()


def _stderr_log(message: str) -> None:
    print(f"{NODE_NAME}: {message}", file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    # SIGINT/SIGTERM end the spin after the callback in progress (run_node's stop flag);
    # any failure still turns torque off (on_close)
    return run_node("ccr_dynamixel_driver_node", DriverNode, argv, spin_period=SPIN_TIMEOUT)


if __name__ == "__main__":
    sys.exit(main())
