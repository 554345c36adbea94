"""The driver's messages: motor states, the /diagnostics statuses of the bus and of each servo,
and CommandApplied (a fresh command as the bus got it). Conversions only; the node sends them.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from ccr_common import stamps
from ccr_common.diagnostics import UpdateStats, kv
from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus_machine import (
    Applied,
    CycleReport,
    DriverState,
    ServoStatus,
    TendonDriver,
)
from ccr_dynamixel_driver.command_timing import Verdict
from ccr_dynamixel_driver.config import NODE_NAME, DriverConfig
from ccr_dynamixel_driver.publisher_guard import PublisherGuard
from ccr_msgs.msg import CommandApplied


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
    elif report.state in (DriverState.IDLE, DriverState.STOPPED):
        st.level = DiagnosticStatus.OK
        st.message = f"not commanded (driver {report.state.value})"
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
        kv("error_bits", ",".join(p.decode_error_bits(s.last_error)) or "none"),
        kv("alarms", ",".join(p.decode_error_bits(s.alarm_bits)) or "none"),
        kv("faulted", s.faulted),
        kv("temperature_c", s.temperature_c),
        kv("voltage_v", s.voltage_v),
        kv("present_ticks", s.present_ticks),
        kv("goal_ticks", s.goal_ticks),
        kv("clamped", s.clamped),
        kv("clamp_events", s.clamp_events),
        kv("model_number", s.model_number),
        kv("reads_ok", s.reads_ok),
        kv("rx_timeouts", s.rx_timeouts),
        kv("rx_corrupt", s.rx_corrupt),
        kv("rx_other", s.rx_other),
        kv("command_errors", s.command_errors),
    ]
    return st


def bus_status(report: CycleReport, driver: TendonDriver, cycle: UpdateStats,
               latency: UpdateStats, guard: PublisherGuard | None = None,
               node_name: str = NODE_NAME) -> DiagnosticStatus:
    """The bus status: the driver's state and counters, the cycle's timing (deadline: the
    period), the command-to-write latency, the refused commands and who publishes them."""
    st = DiagnosticStatus()
    st.name = f"{node_name}: bus"
    st.hardware_id = driver.config.port
    fault = guard is not None and guard.fault
    if report.state in (DriverState.IDLE, DriverState.STOPPED):
        st.level = DiagnosticStatus.OK  # not commanding on purpose (inactive, or closed)
    elif report.state is not DriverState.RUNNING or fault:
        st.level = DiagnosticStatus.ERROR
    elif report.holding:
        st.level = DiagnosticStatus.WARN
    else:
        st.level = DiagnosticStatus.OK
    st.message = f"{guard.message()}; {report.message}" if fault else report.message
    age = report.command_age
    refused = driver.timing.refused
    window = latency.window()
    figures = ("none", "none", "none") if window is None else tuple(
        f"{1e3 * v:.3f}" for v in window)
    st.values = [
        kv("state", report.state.value),
        kv("holding", report.holding),
        kv("command_age_s", "none" if age is None else f"{age:.3f}"),
        kv("cycle_time_ms", f"{report.duration * 1e3:.3f}"),
        kv("cycles", report.cycle_index),
        kv("sync_writes", driver.sync_writes),
        kv("commands_accepted", driver.commands_accepted),
        kv("commands_rejected", driver.commands_rejected),
        kv("bus_losses", driver.bus_losses),
        kv("reconnects", driver.reconnects),
        *cycle.key_values(),
        kv("command_write_latency_median_ms", figures[0]),
        kv("command_write_latency_p99_ms", figures[1]),
        kv("command_write_latency_max_ms", figures[2]),
        kv("commands_applied", driver.commands_applied),
        kv("commands_refused_stale", refused[Verdict.STALE]),
        kv("commands_refused_repeated", refused[Verdict.REPEATED]),
        kv("commands_refused_ahead", refused[Verdict.AHEAD]),
        kv("commands_refused_publishers", 0 if guard is None else guard.refused),
        kv("command_publishers", ", ".join(guard.names) if fault else "one or none"),
    ]
    return st


def command_applied(applied: Applied, config: DriverConfig, node_name: str) -> CommandApplied:
    """CommandApplied of a write: the command's own stamp (copied as integers), when the write
    ended on the node's clock, and the goals as written back in metres."""
    msg = CommandApplied()
    if applied.stamp_ns is not None:
        msg.header.stamp = stamps.from_ns(applied.stamp_ns)
    msg.header.frame_id = node_name
    msg.applied = stamps.from_ns(applied.applied_ns)
    msg.names = list(config.tendons)
    msg.displacement = [math.nan if t is None else config.displacement_of(k, t)
                        for k, t in enumerate(applied.goal_ticks)]
    return msg
