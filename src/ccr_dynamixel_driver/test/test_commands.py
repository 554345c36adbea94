"""The node's command path: a fresh command written at once and reported on
ccr/command_applied, stale, repeated and resent commands refused and counted, a controller that
re-sends its held command left to the driver's own hold and torque off, and the timing figures
on /diagnostics. The node is a subprocess on the shipped driver.yaml; the emulator logs every
instruction packet it receives.
"""

from __future__ import annotations

import os
import random
import signal
from collections.abc import Callable
from typing import Any

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("ccr_msgs.msg")

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402

from ccr_common import stamps  # noqa: E402
from ccr_dynamixel_driver import protocol as p  # noqa: E402
from ccr_dynamixel_driver.emulator_process import EmulatorProcess  # noqa: E402

NS = 1_000_000_000
#: driver.yaml: zero_ticks 512, directions +1 (the radius is the fixture's RADIUS)
ZERO = 512
#: the bound on a fresh command's wait for the bus, receipt to the end of its SYNC_WRITE (the
#: write takes about 0.3 ms; a write to the pty wakes the emulator, which can preempt the
#: driver on a shared core before the write returns: up to 4.6 ms were seen beside a busy
#: loop per core, so the median of the commands is held to it; written at the next 25 Hz tick
#: instead, the median would be about 20 ms)
WRITE_BOUND_MS = 5.0
COUNTS = ("commands_applied", "commands_refused_stale", "commands_refused_repeated",
          "commands_refused_ahead", "commands_rejected", "skipped_inputs")


def ticks_of(displacement: float, radius: float) -> int:
    return ZERO + round(displacement / radius / p.RAD_PER_TICK)


def sync_write_of(ticks: list[int]) -> bytes:
    """The parameters of the SYNC_WRITE of these goals to ids 1, 2, 3."""
    body = b"".join(bytes([i]) + p.word_bytes(t) for i, t in zip((1, 2, 3), ticks, strict=True))
    return bytes([p.ADDR_GOAL_POSITION, 2]) + body


def counted(ros: Any) -> int:
    """Every command the driver reports having seen: applied, refused, rejected or skipped."""
    values = ros.bus_values()
    return sum(int(values.get(k, 0)) for k in COUNTS)


def started(ros: Any, start_node: Callable[..., Any], emu: EmulatorProcess,
            **parameters: Any) -> Any:
    node = start_node(emu.port, **parameters)
    node.wait_for_output(r"ready \(u1=id 1, u2=id 2, u3=id 3\)", ros.START_TIMEOUT)
    ros.spin_until(lambda: ros.bus_values().get("state") == "running"
                   and ros.node.count_subscribers("/ccr/tendon_command") == 1
                   and ros.pub.get_subscription_count() == 1, 10.0, "the driver running")
    return node


def test_fresh_command_written_at_once_and_reported(
        ros: Any, start_node: Callable[..., Any]) -> None:
    rng = random.Random(5)
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        started(ros, start_node, emu)
        sent = []
        for k in range(1, 13):
            d = [1e-4 * k, -2e-4 * k, 5e-4 * (k % 3)]
            msg = ros.command(d)
            stamp = stamps.to_ns(msg.header.stamp)
            ros.spin_until(lambda s=stamp: any(stamps.to_ns(a.header.stamp) == s
                                               for a in ros.applied), 5.0, f"command {k} applied")
            sent.append((stamp, d))
            ros.spin_for(rng.uniform(0.0, 0.04))  # every phase of the driver's 25 Hz timer
        by_stamp = {stamps.to_ns(a.header.stamp): a for a in ros.applied}
        assert len(ros.applied) == len(sent)  # one report per fresh command, no other
        log = emu.packets()
        writes = [params for _, i, inst, params in log
                  if i == p.BROADCAST_ID and inst == p.INST_SYNC_WRITE]
        for stamp, d in sent:
            a = by_stamp[stamp]
            ticks = [ticks_of(x, ros.RADIUS) for x in d]
            assert a.header.frame_id == "/ccr_dynamixel_driver"
            assert list(a.names) == list(ros.NAMES)
            # the goals as written, back in metres (the tick rounding shows)
            assert list(a.displacement) == pytest.approx(
                [(t - ZERO) * p.RAD_PER_TICK * ros.RADIUS for t in ticks], abs=1e-12)
            assert stamps.to_ns(a.applied) >= stamp  # the same clock, after the command
            assert sync_write_of(ticks) in writes, (d, ticks)  # what the bus got
        # written at once, not at the timer's next tick
        ros.spin_until(lambda: int(ros.bus_values().get("commands_applied", 0)) >= len(sent),
                       5.0, "the bus status counting every command")
        v = ros.bus_values()
        print(f"\ncommand-to-write latency: median {v['command_write_latency_median_ms']} ms, "
              f"max {v['command_write_latency_max_ms']} ms; cycle median "
              f"{v['update_median_ms']} ms, p99 {v['update_p99_ms']} ms")
        assert float(v["command_write_latency_median_ms"]) <= WRITE_BOUND_MS, v
        assert 0.0 < float(v["command_write_latency_median_ms"]) <= float(
            v["command_write_latency_p99_ms"]) <= float(v["command_write_latency_max_ms"])
        # the cycle's timing with the same keys as every node's, and nothing refused
        assert 0.0 < float(v["update_median_ms"]) <= float(v["update_max_ms"])
        assert int(v["updates"]) > 0 and int(v["deadline_misses"]) >= 0
        assert {k: v[k] for k in ("skipped_inputs", "commands_refused_stale",
                                  "commands_refused_repeated", "commands_refused_ahead")} == {
            "skipped_inputs": "0", "commands_refused_stale": "0",
            "commands_refused_repeated": "0", "commands_refused_ahead": "0"}


def test_stale_repeated_and_resent_commands_refused(
        ros: Any, start_node: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        started(ros, start_node, emu)
        seen = [counted(ros)]

        def send(d: list[float], stamp_ns: int) -> None:
            # one at a time: each is alone in the driver's keep-last-1 queue
            ros.command(d, stamp_ns)
            seen.append(seen[-1] + 1)
            ros.spin_until(lambda: counted(ros) >= seen[-1], 5.0, "the command counted")

        def now() -> int:
            return ros.node.get_clock().now().nanoseconds

        def goals() -> list[int]:
            return [emu.register(i, "goal_position") for i in (1, 2, 3)]

        a = now() - NS // 8  # 0.125 s old: within command_timeout (0.25 s)
        send([0.001, 0.0, 0.0], a)
        ros.spin_until(lambda: goals() == [ZERO + 39, ZERO, ZERO], 5.0, "the first command")
        ros.spin_for(0.2)  # a is now older than command_timeout
        other = [-0.002, 0.002, 0.002]
        send(other, a)  # a held command re-sent: the same stamp
        send(other, a - NS // 25)  # a resent history: older
        send(other, a + NS // 100)  # newer than a, but waited too long
        send(other, now() + 10 * NS)  # a clock 10 s ahead
        v = ros.bus_values()
        assert (v["commands_applied"], v["commands_refused_repeated"],
                v["commands_refused_stale"], v["commands_refused_ahead"]) == ("1", "2", "1", "1")
        assert len(ros.applied) == 1 and goals() == [ZERO + 39, ZERO, ZERO]
        # a burst of a reliable writer's old history, as after a link cut: nothing applied,
        # everything refused or skipped (replaced in the queue before it was taken)
        before = {k: int(v[k]) for k in COUNTS}
        for k in range(10):
            ros.command([0.003, 0.003, 0.003], a - k * NS // 25)
        ros.spin_until(lambda: counted(ros) >= seen[-1] + 10, 5.0, "the burst counted")
        v = ros.bus_values()
        assert int(v["commands_refused_repeated"]) - before["commands_refused_repeated"] + int(
            v["skipped_inputs"]) - before["skipped_inputs"] == 10
        assert v["commands_applied"] == "1" and goals() == [ZERO + 39, ZERO, ZERO]
        ros.spin_for(0.2)
        assert len(ros.applied) == 1
        # and a fresh one is taken
        b = now()
        ros.command(other, b)
        ros.spin_until(lambda: ros.applied and stamps.to_ns(ros.applied[-1].header.stamp) == b,
                       5.0, "the fresh command applied")
        ros.spin_until(lambda: goals() == [ZERO - 78, ZERO + 78, ZERO + 78], 5.0, "its goals")


def test_re_sent_held_command_holds_then_torque_off_then_back(
        ros: Any, start_node: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        started(ros, start_node, emu)
        held = ros.command([0.001, 0.0, 0.0])
        stamp = stamps.to_ns(held.header.stamp)
        ros.spin_until(lambda: len(ros.applied) == 1, 5.0, "the command applied")

        def torque() -> list[int]:
            return [emu.register(i, "torque_enable") for i in (1, 2, 3)]

        def resend() -> None:  # a controller without input re-sends its held command
            ros.command([0.001, 0.0, 0.0], stamp)

        mark = len(ros.diags)
        ros.spin_until(lambda: any(st.level == DiagnosticStatus.WARN and "holding" in st.message
                                   for st in ros.bus_statuses(mark)), 5.0,
                       "the driver holding by itself", every=resend)
        assert torque() == [1, 1, 1]
        ros.spin_until(lambda: torque() == [0, 0, 0], 10.0, "torque off", every=resend)
        ros.spin_until(lambda: "torque off" in ros.bus_statuses()[-1].message, 2.0,
                       "the driver reporting torque off", every=resend)
        assert len(ros.applied) == 1 and int(ros.bus_values()["commands_refused_repeated"]) > 5
        # a fresh command: torque on again at the present positions, reported when written
        fresh = ros.command([0.001, 0.0, 0.0])
        ros.spin_until(lambda: torque() == [1, 1, 1] and len(ros.applied) == 2, 5.0,
                       "torque back on and the command applied")
        assert stamps.to_ns(ros.applied[-1].header.stamp) == stamps.to_ns(fresh.header.stamp)


def test_a_burst_while_the_driver_waits_leaves_only_the_newest(
        ros: Any, start_node: Callable[..., Any]) -> None:
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        node = started(ros, start_node, emu)
        first = ros.command([0.0, 0.0, 0.0])  # the count of skips starts at a writer's first
        ros.spin_until(lambda: ros.applied and ros.applied[-1].header.stamp == first.header.stamp,
                       5.0, "the first command applied")
        ros.spin_until(lambda: counted(ros) >= 1, 5.0, "the first command counted")
        before = {k: int(ros.bus_values()[k]) for k in COUNTS}
        # ten fresh commands reach a driver that cannot take them yet (stopped, as a driver
        # behind on a loaded machine): its keep-last-1 queue keeps the newest
        os.kill(node.pid, signal.SIGSTOP)
        try:
            sent = [ros.command([1e-4 * k, 0.0, 0.0]) for k in range(1, 11)]
            ros.spin_for(0.1)
        finally:
            os.kill(node.pid, signal.SIGCONT)
        newest = stamps.to_ns(sent[-1].header.stamp)
        ros.spin_until(lambda: ros.applied and stamps.to_ns(ros.applied[-1].header.stamp)
                       == newest, 5.0, "the newest command applied")
        ros.spin_until(lambda: counted(ros) >= sum(before.values()) + 10, 5.0,
                       "the burst counted")
        v = ros.bus_values()
        delta = {k: int(v[k]) - before[k] for k in COUNTS}
        # every one is accounted for: taken, or skipped (replaced before it was taken)
        assert delta["commands_applied"] + delta["skipped_inputs"] == 10, delta
        assert delta["skipped_inputs"] >= 1, delta
        assert emu.register(1, "goal_position") == ticks_of(1e-3, ros.RADIUS)
