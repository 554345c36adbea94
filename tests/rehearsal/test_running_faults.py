"""Faults of a running rehearsal graph, one graph start shared by the tests of this module.

The tests run in file order, each on the graph the previous one left: marker dropouts and an
occlusion (1), the serial link gone (2), an overload alarm (3), a hung controller (the
driver's hold and torque-off timeouts), malformed messages on every input topic (7; the peer
publishing commands is a second command publisher to the driver), and last
SIGINT to ccr-launch (5), which ends the graph and completes the bag. Each fault test checks
that the bag holds every message the peer heard before the fault. Times measured are printed
(pytest -s shows them).
"""

from __future__ import annotations

import math
import os
import re
import signal
import time
from collections.abc import Iterator

import pytest

from ccr_bringup.bag_reader import BagReader
from ccr_common import topics
from rehearsal_graph import (
    BRIDGE,
    CONTROLLER,
    DRIVER,
    EMULATOR,
    SIM,
    Rehearsal,
    level,
    report_times,
    running,
    stamp_ns,
    values,
)

#: the driver's timeouts and the emulator's outage, as the shipped config files set them
COMMAND_TIMEOUT = 0.25
TORQUE_OFF_TIMEOUT = 2.0
DISCONNECT = 2.0
RESUME_RAMP = 1.0
MIDPOINT_TIMEOUT = 0.25  # the controller's (config/controller.yaml)
TIP1 = ",".join(f"arm1_tip_{i}" for i in range(4))  # every marker of arm 1's tip
IDS = (1, 2, 3)
OVERLOADED = 2
#: the bridge's stale_timeout (config/bridge.yaml) plus one marker frame, ns of stamp time
STALE_NS = round((0.2 + 0.04) * 1e9)


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory, ros_domain_id: int) -> Iterator[Rehearsal]:
    yield from running(Rehearsal(tmp_path_factory.mktemp("rehearsal")))


def _report(what: str, **times: float) -> None:
    report_times("rehearsal", what, **times)


def _driver_bus(g: Rehearsal, since: float) -> dict[str, str] | None:
    """The driver's latest bus status since `since`: its values, plus _level and _message."""
    st = g.latest(f"/{DRIVER}: bus", since)
    return None if st is None else {**values(st), "_level": str(level(st)),
                                    "_message": st.message}


def _error_mm(g: Rehearsal, since: float) -> float:
    """Median controller error (mm) over the updates since `since`."""
    errs = sorted(m.error_norm for _, m in g.got(topics.CONTROLLER_STATE, since))
    return 1e3 * errs[len(errs) // 2] if errs else math.inf


def test_marker_dropouts_then_tip_occlusion_hold_and_recover(graph: Rehearsal) -> None:
    g = graph
    t_fault = time.monotonic()
    bus0 = _driver_bus(g, t_fault - 1.0)
    assert bus0 is not None
    g.set_parameters(SIM, marker_occlusion_probability=0.2)
    g.wait_sim(5.0, 30.0)
    g.set_parameters(SIM, occluded_markers=TIP1)
    g.wait_sim(1.0, 10.0)
    g.set_parameters(SIM, marker_occlusion_probability=0.01, occluded_markers="")
    t_light = time.monotonic()

    # withheld: the bridge holds a lost tip for its stale_timeout (0.2 s of marker stamps),
    # then publishes no midpoint until the tip is seen again (judged by stamps: the bridge
    # may run behind the wall clock)
    t_mid = g.wait(lambda: bool(g.got(topics.MIDPOINT, t_light + 0.1)), 10.0,
                   "midpoints after the occlusion")
    dark = g.bag_marker_frames(lambda occluded: all(occluded[:4]), until=t_mid)
    assert len(dark) >= 15, f"only {len(dark)} frames with arm 1's tip occluded"
    mids = [stamp_ns(m) for _, m in g.got(topics.MIDPOINT)]
    withheld = [s for s in mids if dark[0] + STALE_NS < s <= dark[-1]]
    assert not withheld, f"{len(withheld)} midpoints after the tip was lost for 0.2 s"
    # the controller holds: no update and no new command stamped inside the withheld stretch
    # (what it sends meanwhile is its last command again, stamped as that one); when the gap it
    # saw outlasted its midpoint_timeout, it said so (on a loaded machine its queue of
    # midpoints can shorten the gap)
    def inside(m) -> bool:
        return dark[0] + STALE_NS < stamp_ns(m) <= dark[-1]
    states = g.got(topics.CONTROLLER_STATE)
    assert not [m for _, m in states if inside(m)]
    assert not [m for _, m in g.got(topics.TENDON_COMMAND) if inside(m)]
    r_last = max(t for t, m in states if stamp_ns(m) <= dark[0] + STALE_NS)
    r_next = min(t for t, m in states if stamp_ns(m) > dark[-1])
    held = [m for t, m in g.got(topics.TENDON_COMMAND, r_last + 0.02) if t < r_next]
    gap = r_next - r_last
    if gap > MIDPOINT_TIMEOUT + 0.3:
        assert any("holding the last command" in st.message for t, st in
                   g.statuses(f"/{CONTROLLER}: control", r_last) if t <= r_next), gap
    print(f"\n[rehearsal] markers: the controller went {gap:.2f} s without a midpoint "
          f"({len(held)} held commands)")
    # the driver refuses the re-sent commands (stamped as the last one it took): it holds by
    # itself once they outlast its command_timeout (one of them may be replaced in its
    # keep-last-1 queue by the next, fresh, command before it is taken)
    if len(held) >= 2:
        g.wait(lambda: (b := _driver_bus(g, r_next)) is not None
               and int(b["commands_refused_repeated"]) > int(bus0["commands_refused_repeated"]),
               5.0, "the driver counting the re-sent commands")
    # both recover
    t_ctl = g.wait(lambda: any(st.message == "running" for _, st in
                               g.statuses(f"/{CONTROLLER}: control", r_next)), 5.0,
                   "the controller running again")
    t_ok = g.wait(lambda: _error_mm(g, time.monotonic() - 1.0) < 2.0, 30.0,
                  "the error back under 2 mm")
    g.assert_no_nan()
    n = g.assert_bag_holds_until(t_fault)
    _report("markers", bridge_recovers=t_mid - t_light, controller_recovers=t_ctl - t_light,
            error_under_2mm=t_ok - t_light)
    print(f"[rehearsal] bag holds all {n} checked messages before the fault")


def test_serial_link_gone_reconnects_and_resumes(graph: Rehearsal) -> None:
    g = graph
    before = g.emulator_servos(time.monotonic() - 1.0)
    bus0 = _driver_bus(g, time.monotonic() - 1.0)
    assert bus0 is not None and bus0["state"] == "running"
    t_fault = time.monotonic()
    g.call_trigger(f"/{EMULATOR}/disconnect")
    t_lost = g.wait(lambda: (b := _driver_bus(g, t_fault)) is not None
                    and b["state"] == "reconnecting" and b["_level"] == "2", 5.0,
                    "the driver reporting the lost bus on /diagnostics (ERROR)")
    t_back = g.wait(lambda: (b := _driver_bus(g, t_lost)) is not None
                    and b["state"] == "running"
                    and int(b["reconnects"]) == int(bus0["reconnects"]) + 1, 15.0,
                    "the driver reconnected")
    assert t_back - t_fault >= DISCONNECT  # not before the port was back
    # every id pinged again, torque back on, goals written again
    t_diag = time.monotonic() + 1.0
    g.wait(lambda: len(g.emulator_servos(t_diag)) == len(IDS), 5.0, "emulator diagnostics")
    after = g.emulator_servos(t_diag)
    for i in IDS:
        assert int(after[i]["pings"]) > int(before[i]["pings"]), (i, before[i], after[i])
        assert after[i]["torque_enable"] == "1", (i, after[i])
        assert int(after[i]["goal_writes"]) > int(before[i]["goal_writes"]), (i, after[i])
    # no replay: when torque came back each goal was the servo's present position, and no
    # goal moved faster in the resume ramp than the controller's commands did before
    goals = g.got(topics.SERVO_GOALS, t_back - 1.0)
    states = g.got(topics.SERVO_STATES, t_back - 1.0)
    first = next(m for t, m in goals if t >= t_back)
    present = min(states, key=lambda tm: abs(tm[0] - t_back))[1]
    tick = math.radians(300.0) / 1023
    for k in range(len(IDS)):
        assert abs(first.position[k] - present.position[k]) <= 1.5 * tick, (
            k, first.position[k] / tick, present.position[k] / tick)

    def steps(samples):
        return max((abs(b.position[k] - a.position[k]) / tick
                    for (_, a), (_, b) in zip(samples, samples[1:], strict=False)
                    for k in range(len(IDS))), default=0.0)
    normal = steps([(t, m) for t, m in g.got(topics.SERVO_GOALS, t_fault - 5.0) if t < t_fault])
    # the driver's resume ramp (resume_ramp_time, 1 s) spans the gap the controller opened
    resumed = steps([(t, m) for t, m in goals if t_back <= t <= t_back + RESUME_RAMP])
    print(f"\n[rehearsal] serial: largest goal step before the outage {normal:.0f} ticks, "
          f"during the resume ramp {resumed:.0f} ticks")
    assert resumed <= max(normal, 2.0) + 2.0, (normal, resumed)
    n = g.assert_bag_holds_until(t_fault)
    _report("serial link", reported_lost=t_lost - t_fault, running_again=t_back - t_fault)
    print(f"[rehearsal] bag holds all {n} checked messages before the fault")


def test_overloaded_servo_flagged_and_no_longer_commanded(graph: Rehearsal) -> None:
    g = graph
    g.set_parameters(EMULATOR, fault_servo_id=OVERLOADED)
    t_fault = time.monotonic()
    g.call_set_bool(f"/{EMULATOR}/overload", True)
    name = f"/{DRIVER}: u{OVERLOADED} (id {OVERLOADED})"
    t_flag = g.wait(lambda: (st := g.latest(name, t_fault)) is not None and level(st) == 2
                    and "no longer commanded" in st.message, 5.0,
                    "the driver flagging the overloaded servo")
    t1 = time.monotonic()
    g.wait(lambda: len(g.emulator_servos(t1)) == len(IDS), 5.0, "emulator diagnostics")
    w1 = {i: int(v["goal_writes"]) for i, v in g.emulator_servos(t1).items()}
    time.sleep(2.0)
    t2 = time.monotonic()
    g.wait(lambda: len(g.emulator_servos(t2)) == len(IDS), 5.0, "emulator diagnostics")
    s2 = g.emulator_servos(t2)
    w2 = {i: int(v["goal_writes"]) for i, v in s2.items()}
    assert w2[OVERLOADED] == w1[OVERLOADED], "the overloaded servo is still commanded"
    assert s2[OVERLOADED]["torque_limit"] == "0"  # its Alarm Shutdown
    for i in IDS:
        if i != OVERLOADED:  # the policy: the others go on following the commands
            assert w2[i] - w1[i] >= 20, (i, w1[i], w2[i])
            st = g.latest(f"/{DRIVER}: u{i} (id {i})", t2 - 0.5)
            assert st is not None and level(st) < 2, st
    bus = _driver_bus(g, t2 - 0.5)
    assert bus is not None and bus["state"] == "running" and bus["holding"] == "False"
    n = g.assert_bag_holds_until(t_fault)
    _report("overload", flagged=t_flag - t_fault)
    print(f"[rehearsal] bag holds all {n} checked messages before the fault")


def test_hung_controller_driver_holds_then_torque_off(graph: Rehearsal) -> None:
    """The driver's own timeouts, with the controller alive but silent (SIGSTOP: the launcher
    cannot see a hang; test_controller_killed covers the dead one)."""
    g = graph
    pid = g.pid("controller")
    t_fault = time.monotonic()
    os.kill(pid, signal.SIGSTOP)
    try:
        t_hold = g.wait(lambda: (b := _driver_bus(g, t_fault)) is not None
                        and b["holding"] == "True", 5.0, "the driver holding")
        t_off = g.wait(lambda: len(s := g.emulator_servos(t_fault + TORQUE_OFF_TIMEOUT)) == 3
                       and all(v["torque_enable"] == "0" for v in s.values()), 10.0,
                       "torque off on every servo")
        # the driver reports it on its next diagnostics cycle (the emulator may show it first)
        g.wait(lambda: (b := _driver_bus(g, t_fault)) is not None
               and "torque off" in b["_message"], 2.0, "the driver reporting torque off")
    finally:
        os.kill(pid, signal.SIGCONT)
    t_cont = time.monotonic()
    t_on = g.wait(lambda: len(s := g.emulator_servos(t_cont)) == 3
                  and all(s[i]["torque_enable"] == "1" for i in IDS if i != OVERLOADED)
                  and (b := _driver_bus(g, t_cont)) is not None and b["holding"] == "False",
                  15.0, "torque back on and commands followed")
    # hold and release are the driver's: within a cycle and a diagnostics period of its timeouts
    # the command's age counts from the last command before the stop, not from the stop
    t_last = max(t for t, _ in g.got(topics.TENDON_COMMAND) if t <= t_fault + 0.01)
    assert COMMAND_TIMEOUT - 0.02 <= t_hold - t_last <= COMMAND_TIMEOUT + 1.0
    assert TORQUE_OFF_TIMEOUT <= t_off - t_fault <= TORQUE_OFF_TIMEOUT + 1.5
    n = g.assert_bag_holds_until(t_fault)
    _report("hung controller", hold=t_hold - t_fault, torque_off=t_off - t_fault,
            torque_back_after_resume=t_on - t_cont)
    print(f"[rehearsal] bag holds all {n} checked messages before the fault")


def test_malformed_messages_dropped_with_throttled_warning(graph: Rehearsal) -> None:
    from geometry_msgs.msg import Point, PointStamped
    from sensor_msgs.msg import JointState

    from ccr_msgs.msg import MarkerArray, TendonCommand

    g = graph
    pubs = {topic: g.peer.publisher(msg_type, topic, depth=100) for msg_type, topic in (
        (TendonCommand, topics.TENDON_COMMAND), (JointState, topics.SERVO_STATES),
        (MarkerArray, topics.MARKERS), (PointStamped, topics.MIDPOINT))}
    nan = float("nan")
    bad = {
        topics.TENDON_COMMAND: [  # the driver's input
            TendonCommand(names=["u1", "u2", "u3"], displacement=[0.0, nan, 0.0]),
            TendonCommand(names=["u1", "u2"], displacement=[0.0, 0.0, 0.0]),
            TendonCommand(names=["u1", "u2", "uX"], displacement=[0.0, 0.0, 0.0])],
        topics.SERVO_STATES: [  # the simulated plant's input
            JointState(name=["id_1", "id_2", "id_3"], position=[0.0, nan, 0.0]),
            JointState(name=["id_1", "id_2", "id_3"], position=[0.0, 0.0]),
            JointState(name=["id_1", "id_2", "id_9"], position=[0.0, 0.0, 0.0])],
        topics.MARKERS: [  # the bridge's input
            MarkerArray(names=["base_0", "base_1", "base_2"],
                        positions=[Point(x=nan), Point(), Point()],
                        occluded=[False, False, False]),
            MarkerArray(names=["base_0", "base_1", "base_2"], positions=[Point(), Point()],
                        occluded=[False, False, False])],
        topics.MIDPOINT: [PointStamped(point=Point(x=nan, y=0.0, z=0.3))],  # the controller's
    }
    g.wait(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 10.0,
           "subscribers of every input topic")
    mark = len(g.launch.output())
    t0 = time.monotonic()
    before = {n: values(st) for n, st in ((n, g.latest(n, t0 - 2.0)) for n in (
        f"/{DRIVER}: bus", f"/{SIM}: simulation", f"/{BRIDGE}: midpoint",
        f"/{CONTROLLER}: control"))
        if st is not None}
    for _ in range(20):  # 20 of each within about 1 s: a throttled warning, not 20
        for topic, msgs in bad.items():
            for m in msgs:
                pubs[topic].publish(m)
        time.sleep(0.05)
    time.sleep(2.5)
    t1 = time.monotonic()
    # every node is still running and still doing its work
    assert g.launch.returncode is None and "exited with code" not in g.launch.output()[mark:]
    g.wait(lambda: bool(g.got(topics.MIDPOINT, t1)) and bool(g.got(topics.PLANT_STATE, t1))
           and bool(g.got(topics.CONTROLLER_STATE, t1)), 10.0, "the loop going on")
    g.wait(lambda: all(g.latest(n, t1) is not None for n in before), 5.0,
           "every node's diagnostics after the malformed messages")
    bus = _driver_bus(g, t1)
    assert bus is not None and bus["state"] == "running"
    # counted as dropped (keep-last queues of busy nodes and best-effort sensor streams may
    # lose some of a burst before the node sees them: each kind is checked in the log below)
    for name, key, least in ((f"/{DRIVER}: bus", "commands_rejected", 3),
                             (f"/{SIM}: simulation", "commands_rejected", 3),
                             (f"/{BRIDGE}: midpoint", "refused", 2),
                             (f"/{CONTROLLER}: control", "refused_inputs", 1)):
        now = int(values(g.latest(name, t1))[key])
        assert now - int(before[name][key]) >= least, (name, key, before[name][key], now)
    # said, and throttled: 20 of each within about 1 s give a line or two per throttle (the
    # driver and the controller have one for every kind, the sim one per reason)
    out = g.launch.output()[mark:]
    for node, kind in (("driver", "ignoring tendon command"),
                       ("sim", "servo states: non-finite angle"),
                       ("sim", "3 names but 2 positions"),
                       ("sim", r"unknown joints \['id_9'\]"),
                       ("bridge", "NaN or inf"), ("bridge", "differ in length"),
                       ("controller", "input refused")):
        lines = re.findall(rf"\[{node}\s*\].*{kind}", out)
        assert 1 <= len(lines) <= 3, (node, kind, len(lines))
    for topic in (topics.MOTOR_STATES, topics.PLANT_STATE):
        assert all(all(math.isfinite(x) for x in (m.position if hasattr(m, "position")
                                                  else m.q))
                   for _, m in g.got(topic, t0)), topic
    # the peer's publisher made it a second commander of the servos: the driver named both
    # and applied no command meanwhile; with the peer's publisher gone it resumes
    fault = (f"more than one publisher on /{topics.TENDON_COMMAND}: /{CONTROLLER}, "
             "/rehearsal_peer; applying no command until one is left")
    assert any(level(st) == 2 and st.message.startswith(fault)
               for _, st in g.statuses(f"/{DRIVER}: bus", t0)), "the second publisher"
    g.peer.node.destroy_publisher(pubs.pop(topics.TENDON_COMMAND))
    t2 = time.monotonic()
    g.wait(lambda: (b := _driver_bus(g, t2)) is not None and b["_level"] != "2"
           and b["holding"] == "False", 15.0, "the driver commanding again")
    n = g.assert_bag_holds_until(t0)
    print(f"\n[rehearsal] malformed messages: bag holds all {n} checked messages before them")


def test_sigint_to_the_launcher_stops_everything_torque_off_bag_complete(
        graph: Rehearsal) -> None:
    g = graph
    t_fault = time.monotonic()
    rc, took = g.interrupt()
    out = g.launch.output()
    assert rc == 0, out[-4000:]
    m = re.search(r"exit codes: (.*)", out)
    assert m, out[-3000:]
    codes = dict(item.split("=") for item in m.group(1).split(", "))
    assert set(codes) == {"recorder", "sim", "emulator", "bridge", "controller", "driver"}
    assert all(c == "0" for c in codes.values()), codes
    # each node within 5 s of its SIGINT (the launcher's grace: no SIGTERM, no SIGKILL needed);
    # the launcher stops them one after the other, driver first, recorder last
    stops = {n: float(t) for n, t in re.findall(r"\[launch\] (\w+) stopped in ([\d.]+) s", out)}
    assert set(stops) == set(codes) and max(stops.values()) < 5.0, stops
    assert "still running after" not in out
    assert "torque_enable at exit {1: 0, 2: 0, 3: 0}" in out, out[-3000:]
    reader = BagReader(g.bag)
    assert reader.complete, "the bag has no summary"
    summary = reader.summary()
    for topic in (topics.MARKERS, topics.MIDPOINT, topics.TENDON_COMMAND, topics.MOTOR_STATES,
                  topics.SERVO_STATES, topics.SERVO_GOALS, topics.PLANT_STATE,
                  topics.CONTROLLER_STATE, topics.DIAGNOSTICS):
        assert summary.topics[topics.resolve(topic)].count > 0, topic
    n = g.assert_bag_holds_until(t_fault, timeout=0.0)
    _report("SIGINT", graph_stopped=took, **{f"{n}_stopped": t for n, t in stops.items()})
    print(f"[rehearsal] complete bag holds all {n} checked messages")


