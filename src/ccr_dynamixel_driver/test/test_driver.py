"""TendonDriver through the real dynamixel-sdk against the emulated AX-12A bus."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus_machine import (
    SILENT_CYCLES_BEFORE_LOST,
    CommandError,
    DriverState,
    StartupError,
    TendonDriver,
)
from ccr_dynamixel_driver.command_timing import Verdict
from ccr_dynamixel_driver.config import DriverConfig
from ccr_dynamixel_driver.emulator_process import EmulatorProcess

MakeDriver = Callable[..., TendonDriver]
NAMES = ["u1", "u2", "u3"]


def goals(emu: EmulatorProcess) -> list[int]:
    return [emu.register(i, "goal_position") for i in (1, 2, 3)]


def cycle_until(drv: TendonDriver, done: Callable[[], bool], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, f"not reached in {timeout} s: {drv.message}"
        drv.cycle()
        time.sleep(0.005)


def test_startup_handshake(emulator: EmulatorProcess, make_driver: MakeDriver) -> None:
    emulator.set_register(3, "present_position", 100)  # outside [300, 700]
    emulator.set_register(2, "status_return_level", 1)  # writes unanswered until fixed
    drv = make_driver(start=False, moving_speed=10)  # 23 ticks/s: u3 is still near 100
    assert drv.state is DriverState.IDLE
    drv.start()
    assert drv.state is DriverState.RUNNING
    for i in (1, 2, 3):
        reg = {n: emulator.register(i, n) for n in (
            "return_delay", "cw_angle_limit", "ccw_angle_limit", "torque_limit",
            "moving_speed", "torque_enable", "status_return_level")}
        assert reg == {"return_delay": 0, "cw_angle_limit": 300, "ccw_angle_limit": 700,
                       "torque_limit": 600, "moving_speed": 10, "torque_enable": 1,
                       "status_return_level": 2}
        # the first thing each servo heard was a PING
        first = next(inst for sid, inst in emulator.instructions() if sid == i)
        assert first == p.INST_PING
    # goal set to the present position (clamped into the limits) before torque came on
    assert goals(emulator) == [512, 512, 300]
    assert [s.model_number for s in drv.servos] == [12, 12, 12]
    ticks = [s.present_ticks for s in drv.servos]
    assert ticks[:2] == [512, 512] and 100 <= ticks[2] < 200  # u3 starts towards 300
    assert all(s.fresh and not s.faulted for s in drv.servos)


def test_displacement_command_lands_as_goal_ticks(emulator: EmulatorProcess,
                                                  driver: TendonDriver) -> None:
    # zero 512/500/530, directions +1/-1/+1, radius 5 mm: 1 mm = 39 ticks
    driver.set_command([0.001, 0.001, -0.1], NAMES)
    report = driver.cycle()
    assert report.state is DriverState.RUNNING and not report.holding
    assert goals(emulator) == [551, 461, 300]
    assert [s.clamped for s in report.servos] == [False, False, True]
    assert [s.goal_ticks for s in report.servos] == [551, 461, 300]
    # matched by name, not by position in the message
    driver.set_command([0.0, -0.002, 0.0005], ["u3", "u1", "u2"])
    driver.cycle()
    assert goals(emulator) == [512 - 78, 500 - 20, 530]
    assert not any(s.clamped for s in driver.servos)
    assert driver.servos[2].clamp_events == 1
    cycle_until(driver, lambda: [s.present_ticks for s in driver.servos] == [434, 480, 530],
                timeout=2.0)


def test_bad_commands_rejected_and_previous_kept(emulator: EmulatorProcess,
                                                 driver: TendonDriver) -> None:
    driver.set_command([0.001, 0.0, 0.0], NAMES)
    for args in (([0.1, 0.1], ["u1", "u2"]), ([float("nan"), 0.0, 0.0], NAMES),
                 ([0.0, 0.0], []), ([0.0, 0.0, 0.0], ["u1", "u2"])):
        with pytest.raises(CommandError):
            driver.set_command(*args)
    assert driver.commands_rejected == 4
    driver.cycle()
    assert goals(emulator) == [551, 500, 530]
    driver.set_command([0.0, 0.0, 0.001])  # no names: configured order
    driver.cycle()
    assert goals(emulator) == [512, 500, 569]


def test_command_timeout_holds_position(emulator: EmulatorProcess,
                                        make_driver: MakeDriver) -> None:
    drv = make_driver(moving_speed=30)  # 3.3 rpm = 68 ticks/s: slow enough to catch mid-way
    drv.set_command([0.1, 0.0, 0.0], NAMES, now=0.0)
    drv.cycle(now=0.0)
    assert goals(emulator)[0] == 700
    time.sleep(0.3)
    drv.cycle(now=0.2)  # still fresh (timeout 0.25 s); reads the moving servos
    seen = [s.present_ticks for s in drv.servos]
    assert 520 < seen[0] < 600
    report = drv.cycle(now=0.26)
    assert report.holding
    assert goals(emulator) == seen  # frozen where they were, not at the stale target
    time.sleep(0.2)
    drv.cycle(now=0.5)
    assert goals(emulator) == seen
    assert abs(emulator.register(1, "present_position") - seen[0]) <= 1
    drv.set_command([0.1, 0.0, 0.0], NAMES, now=0.6)  # a fresh command resumes
    report = drv.cycle(now=0.6)
    assert not report.holding and goals(emulator)[0] == 700


def test_torque_off_after_torque_off_timeout_then_back_with_a_fresh_command(
        emulator: EmulatorProcess, make_driver: MakeDriver) -> None:
    drv = make_driver()
    assert drv.config.torque_off_timeout == 2.0 and drv.config.resume_ramp_time == 1.0
    drv.set_command([0.001, 0.0, 0.0], NAMES, now=0.0)
    drv.cycle(now=0.0)
    assert drv.cycle(now=1.0).holding  # stale: hold first, torque still on
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]
    report = drv.cycle(now=2.1)
    assert drv.torque_released and report.message.startswith("torque off")
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [0, 0, 0]
    syncs = emulator.get_stats().get("sync_writes", 0)
    drv.cycle(now=2.5)
    assert emulator.get_stats().get("sync_writes", 0) == syncs  # nothing commanded meanwhile
    drv.set_command([0.002, 0.0, 0.0], NAMES, now=3.0)
    drv.cycle(now=3.0)
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]
    held = goals(emulator)  # back on where they are: the ramp starts there
    present = [emulator.register(i, "present_position") for i in (1, 2, 3)]
    assert all(abs(g - x) <= 1 for g, x in zip(held, present, strict=True)), (held, present)
    drv.set_command([0.002, 0.0, 0.0], NAMES, now=3.5)
    drv.cycle(now=3.5)
    assert held[0] < goals(emulator)[0] < 512 + 78  # half way
    drv.set_command([0.002, 0.0, 0.0], NAMES, now=4.1)
    drv.cycle(now=4.1)
    assert goals(emulator)[0] == 512 + 78 and not drv.torque_released


def test_no_command_at_start_holds_start_position(emulator: EmulatorProcess,
                                                  driver: TendonDriver) -> None:
    report = driver.cycle()
    assert report.holding and report.command_age is None
    assert goals(emulator) == [512, 512, 512]


def test_wrong_model_number_refused(make_config: Callable[..., DriverConfig]) -> None:
    with EmulatorProcess(ids=(1, 2, 3), models={2: 18}) as emu:
        drv = TendonDriver(make_config(emu.port))
        with pytest.raises(StartupError) as info:
            drv.start()
        text = str(info.value)
        assert "id 2" in text and "model number 18" in text and "AX-12A (12)" in text
        assert "id 1" not in text and "id 3" not in text
        assert not drv.bus.is_open
        # refused before touching anything: no WRITE reached any servo
        for i in (1, 2, 3):
            assert emu.counters(i)["instructions"].get(p.INST_WRITE, 0) == 0
            assert emu.register(i, "torque_enable") == 0
        assert drv.shutdown() == {1: "never configured", 2: "never configured",
                                  3: "never configured"}
        assert emu.get_stats().get("inst_0x03", 0) == 0


def test_start_survives_a_lost_and_a_garbled_reply(emulator: EmulatorProcess,
                                                    make_driver: MakeDriver) -> None:
    emulator.drop_replies(1, servo_id=2)  # its first PING
    emulator.corrupt_replies(1, servo_id=3)
    drv = make_driver()
    assert drv.state is DriverState.RUNNING
    assert emulator.get_stats()["dropped"] == 1 and emulator.get_stats()["corrupted"] == 1
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]


def test_silent_servo_refused_at_start(emulator: EmulatorProcess,
                                       make_driver: MakeDriver) -> None:
    emulator.set_online(3, False)
    drv = make_driver(start=False)
    with pytest.raises(StartupError, match=r"servo id 3 \(u3\) did not answer a ping"):
        drv.start()


def test_corrupted_replies_counted_and_survived(emulator: EmulatorProcess,
                                                driver: TendonDriver) -> None:
    r0 = driver.cycle()
    emulator.corrupt_replies(3)  # the next three status packets: one per servo
    r1 = driver.cycle()
    assert [s.fresh for s in r1.servos] == [False, False, False]
    assert [s.fresh for s in r0.servos] == [True, True, True]  # reports are snapshots
    r2 = driver.cycle()
    assert [s.fresh for s in r2.servos] == [True, True, True]
    assert [s.rx_corrupt for s in driver.servos] == [1, 1, 1]
    assert driver.state is DriverState.RUNNING
    emulator.set_fault_rates(corrupt=0.3)
    for _ in range(30):
        driver.cycle()
    emulator.set_fault_rates(corrupt=0.0)
    injected = emulator.get_stats().get("corrupted", 0)
    assert injected > 3
    assert sum(s.rx_corrupt for s in driver.servos) == injected  # every one counted
    driver.set_command([0.001, 0.001, 0.001], NAMES)
    driver.cycle()
    assert driver.state is DriverState.RUNNING and goals(emulator) == [551, 461, 569]


def test_dropped_replies_counted(emulator: EmulatorProcess, driver: TendonDriver) -> None:
    emulator.drop_replies(2, servo_id=2)
    driver.cycle()
    driver.cycle()
    report = driver.cycle()
    assert [s.rx_timeouts for s in driver.servos] == [0, 2, 0]
    assert report.state is DriverState.RUNNING and all(s.fresh for s in report.servos)


def test_overload_alarm_stops_commanding_that_servo(emulator: EmulatorProcess,
                                                    driver: TendonDriver) -> None:
    driver.set_command([0.0, 0.0, 0.0], NAMES)
    driver.cycle()
    emulator.inject_overload(2)
    report = driver.cycle()
    u2 = report.servos[1]
    assert u2.faulted and u2.alarm_bits == p.ERR_OVERLOAD and u2.last_error == p.ERR_OVERLOAD
    assert not report.servos[0].faulted and not report.servos[2].faulted
    assert "u2" in report.message
    writes_before = emulator.counters(2)["goal_writes"]
    driver.set_command([0.001, 0.001, 0.001], NAMES)
    for _ in range(3):
        driver.cycle()
    assert goals(emulator) == [551, 500, 569]  # u2 keeps its old goal
    assert emulator.counters(2)["goal_writes"] == writes_before
    emulator.inject_overload(2, active=False)  # latched: still not commanded
    driver.cycle()
    assert driver.servos[1].faulted and goals(emulator)[1] == 500


def test_servo_in_alarm_at_start_is_left_alone(emulator: EmulatorProcess,
                                               make_driver: MakeDriver) -> None:
    emulator.inject_overload(2)
    drv = make_driver()  # starts: the other two servos are usable
    assert drv.state is DriverState.RUNNING
    assert [s.faulted for s in drv.servos] == [False, True, False]
    assert emulator.register(2, "torque_limit") == 0  # not re-armed
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 0, 1]
    drv.set_command([0.001, 0.001, 0.001], NAMES)
    drv.cycle()
    assert goals(emulator) == [551, 512, 569]


def test_reconnect_after_disconnect_waits_for_every_id(emulator: EmulatorProcess,
                                                       driver: TendonDriver) -> None:
    driver.set_command([0.001, 0.0, 0.0], NAMES)
    driver.cycle()
    emulator.disconnect()
    report = driver.cycle()
    assert report.state is DriverState.RECONNECTING and driver.bus_losses == 1
    assert not driver.bus.is_open
    for i in (1, 2, 3):  # as if the servos lost power meanwhile
        emulator.set_register(i, "torque_enable", 0)
    emulator.set_online(3, False)
    emulator.reconnect()
    syncs = emulator.get_stats().get("sync_writes", 0)
    writes = [emulator.counters(i)["instructions"].get(p.INST_WRITE, 0) for i in (1, 2)]
    deadline = time.monotonic() + 0.6
    while time.monotonic() < deadline:
        driver.cycle()
        time.sleep(0.005)
    assert driver.state is DriverState.RECONNECTING
    assert "id 3" in driver.message
    assert emulator.get_stats().get("sync_writes", 0) == syncs  # nothing commanded meanwhile
    # and nothing configured on the servos that did answer
    assert [emulator.counters(i)["instructions"].get(p.INST_WRITE, 0) for i in (1, 2)] == writes
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [0, 0, 0]
    emulator.set_online(3, True)
    cycle_until(driver, lambda: driver.state is DriverState.RUNNING, timeout=3.0)
    assert driver.reconnects == 1 and driver.bus.opens >= 2
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]
    held = goals(emulator)[0]  # the goal torque came back with: where servo 1 was
    driver.set_command([0.002, 0.0, 0.0], NAMES)
    driver.cycle()
    assert goals(emulator)[0] == held  # the resume ramp starts where the servo held
    assert emulator.get_stats().get("sync_writes", 0) > syncs
    seen = []

    def ramped() -> bool:
        driver.set_command([0.002, 0.0, 0.0], NAMES)  # fresh commands meanwhile
        seen.append(goals(emulator)[0])
        return seen[-1] == 512 + 78

    cycle_until(driver, ramped, timeout=driver.config.resume_ramp_time + 2.0)
    steps = [b - a for a, b in zip(seen, seen[1:], strict=False)]
    assert min(steps) >= 0 and len(set(seen)) > 3  # through the way there, not one jump


def test_silent_bus_counts_as_lost_and_recovers(emulator: EmulatorProcess,
                                                driver: TendonDriver) -> None:
    for i in (1, 2, 3):
        emulator.set_online(i, False)
    for _ in range(SILENT_CYCLES_BEFORE_LOST - 1):
        assert driver.cycle().state is DriverState.RUNNING
    report = driver.cycle()
    assert report.state is DriverState.RECONNECTING and "no servo answered" in report.message
    for i in (1, 2, 3):
        emulator.set_online(i, True)
    cycle_until(driver, lambda: driver.state is DriverState.RUNNING, timeout=3.0)


def test_shutdown_torque_off_each_servo_attempted(emulator: EmulatorProcess,
                                                  driver: TendonDriver) -> None:
    driver.cycle()
    emulator.set_online(2, False)
    results = driver.shutdown()
    assert results[1] == "ok" and results[3] == "ok" and results[2] != "ok"
    assert emulator.register(1, "torque_enable") == 0
    assert emulator.register(3, "torque_enable") == 0  # attempted after 2 failed
    assert emulator.register(2, "torque_enable") == 1  # unreachable
    assert driver.state is DriverState.STOPPED and not driver.bus.is_open
    assert driver.shutdown() is results or driver.shutdown() == results


def test_shutdown_after_loss_reopens_to_torque_off(emulator: EmulatorProcess,
                                                   driver: TendonDriver) -> None:
    emulator.disconnect()
    assert driver.cycle().state is DriverState.RECONNECTING
    emulator.reconnect()
    assert driver.shutdown() == {1: "ok", 2: "ok", 3: "ok"}
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [0, 0, 0]


def test_shutdown_with_port_gone_does_not_raise(emulator: EmulatorProcess,
                                                driver: TendonDriver) -> None:
    emulator.disconnect()
    results = driver.shutdown()
    assert set(results) == {1, 2, 3}
    assert all(r.startswith("port failed") for r in results.values())


def test_connect_checks_without_writing_then_engage_and_release(
        emulator: EmulatorProcess, make_driver: MakeDriver) -> None:
    drv = make_driver(start=False)
    drv.connect()
    assert drv.bus.is_open and drv.state is DriverState.IDLE
    assert [s.model_number for s in drv.servos] == [p.AX12A_MODEL_NUMBER] * 3
    for i in (1, 2, 3):  # the one write: torque off
        assert emulator.counters(i)["instructions"].get(p.INST_WRITE, 0) == 1
        assert emulator.register(i, "torque_enable") == 0
    assert drv.cycle().state is DriverState.IDLE  # an idle driver sends nothing
    assert emulator.counters(1)["goal_writes"] == 0
    drv.engage()
    assert drv.state is DriverState.RUNNING
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]
    drv.set_command([0.001, 0.0, 0.0])
    drv.cycle()
    assert drv.release() == {1: "ok", 2: "ok", 3: "ok"}
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [0, 0, 0]
    assert drv.bus.is_open and drv.state is DriverState.IDLE
    drv.engage()  # again: no jump to the old command, it holds where the servos are
    report = drv.cycle()
    assert report.holding and report.command_age is None
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]


S = 1_000_000_000  # ns
T0 = 1_800_000_000 * S  # the stamps' clock at the first command (integers, epoch-like)


def settled(drv: TendonDriver) -> None:
    """A round trip on the driver's bus: every byte written before it has been parsed."""
    assert drv.bus.ping(1)[1].ok


def test_a_fresh_command_is_written_when_offered(emulator: EmulatorProcess,
                                                 driver: TendonDriver) -> None:
    driver.cycle()
    reads = emulator.get_stats().get("inst_0x02", 0)
    ordered = driver.parse_command([0.0005, 0.001, 0.001], ["u3", "u1", "u2"])
    assert ordered == (0.001, 0.001, 0.0005)  # in the configured order
    offer = driver.offer_command(ordered, T0, T0 + S // 100, now=5.0)
    assert offer.verdict is Verdict.FRESH and offer.applied is not None
    assert emulator.get_stats().get("inst_0x02", 0) == reads  # a SYNC_WRITE, no read
    settled(driver)
    assert goals(emulator) == [551, 461, 550]  # without a cycle
    a = offer.applied
    assert a.stamp_ns == T0 and a.receipt == 5.0 and a.goal_ticks == (551, 461, 550)
    assert driver.commands_applied == 1 and not driver.holding
    # and the cycle does not write it again: it only reads
    syncs = emulator.get_stats()["sync_writes"]
    report = driver.cycle(now=5.1)
    assert report.applied is None and not report.holding
    settled(driver)
    assert emulator.get_stats()["sync_writes"] == syncs


def test_repeated_older_and_stale_commands_are_refused(emulator: EmulatorProcess,
                                                       driver: TendonDriver) -> None:
    first = driver.parse_command([0.001, 0.0, 0.0], NAMES)
    assert driver.offer_command(first, T0, T0, now=1.0).applied is not None
    other = driver.parse_command([-0.002, 0.002, 0.002], NAMES)
    # the same stamp (a held command re-sent), an older one (a resent history), one older
    # than command_timeout on the driver's clock, one far ahead of it: none moves a servo
    for stamp, clock, verdict in ((T0, T0 + S // 25, Verdict.REPEATED),
                                  (T0 - S // 25, T0 + S // 25, Verdict.REPEATED),
                                  (T0 + S // 25, T0 + S, Verdict.STALE),
                                  (T0 + 10 * S, T0 + S // 25, Verdict.AHEAD)):
        offer = driver.offer_command(other, stamp, clock, now=1.04)
        assert offer.verdict is verdict and offer.applied is None
    settled(driver)
    assert goals(emulator) == [551, 500, 530]
    assert driver.timing.refused == {Verdict.REPEATED: 2, Verdict.STALE: 1, Verdict.AHEAD: 1}
    assert driver.commands_applied == 1
    # a newer one within the timeout is taken
    assert driver.offer_command(other, T0 + S // 25, T0 + S // 20, now=1.05).applied
    settled(driver)
    assert goals(emulator) == [512 - 78, 500 - 78, 530 + 78]


def test_a_re_sent_held_command_holds_then_releases_torque(emulator: EmulatorProcess,
                                                          driver: TendonDriver) -> None:
    # a controller that lost its input re-sends its last command with the same stamp: the
    # driver holds by itself after command_timeout, then lets go after torque_off_timeout
    cmd = driver.parse_command([0.001, 0.0, 0.0], NAMES)
    driver.offer_command(cmd, T0, T0, now=0.0)
    t = 0.0
    while t < 2.2:
        t += 0.04
        clock = T0 + round(t * S)
        assert driver.offer_command(cmd, T0, clock, now=t).verdict is Verdict.REPEATED
        report = driver.cycle(now=t)
        assert report.holding == (t > 0.25), t
        assert driver.torque_released == (t > 2.0), t
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [0, 0, 0]
    # a fresh command re-arms: on the next cycle, as the re-arm's writes wait for replies
    offer = driver.offer_command(cmd, T0 + round(t * S), T0 + round(t * S), now=t)
    assert offer.verdict is Verdict.FRESH and offer.applied is None
    report = driver.cycle(now=t + 0.01)
    assert report.applied is not None and report.applied.stamp_ns == T0 + round(t * S)
    assert report.applied.receipt == t and not report.holding
    assert [emulator.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]


def test_commands_offered_while_reconnecting_are_not_applied(emulator: EmulatorProcess,
                                                             driver: TendonDriver) -> None:
    cmd = driver.parse_command([0.001, 0.0, 0.0], NAMES)
    driver.offer_command(cmd, T0, T0)
    emulator.disconnect()
    driver.cycle()
    assert driver.state is DriverState.RECONNECTING
    offer = driver.offer_command(driver.parse_command([0.002, 0.0, 0.0], NAMES), T0 + 1, T0 + 1)
    assert offer.verdict is Verdict.FRESH and offer.applied is None
    emulator.reconnect()
    cycle_until(driver, lambda: driver.state is DriverState.RUNNING, timeout=3.0)
    for _ in range(3):
        assert driver.cycle().applied is None  # what came meanwhile is not replayed
    settled(driver)
    held = goals(emulator)  # where the servos were (at most 551: the first command's goal)
    assert held[0] <= 551 and driver.holding
    offer = driver.offer_command(cmd, T0 + 2, T0 + 2)
    assert offer.applied is not None  # the next one is, from the hold (the resume ramp)
    assert offer.applied.goal_ticks[0] == held[0]
