"""The rehearsal graph across three hosts (network namespaces on one switch), one graph start
shared by the tests of this module, in file order: the loop across the hosts, the capture
link cut for 2 s, the bus host's link cut, a second command publisher on a fourth host (a
laptop), and last a restart of the control host's nodes. How the graph splits: split_graph.py.
Figures are printed (pytest -s shows them).
"""

from __future__ import annotations

import math
import re
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from netns import Network, unavailable
from split_graph import (
    COMMAND_TIMEOUT,
    CONTROLLER,
    DRIVER,
    EMULATOR,
    TORQUE_OFF_TIMEOUT,
    SplitRehearsal,
    answered,
    first_rms_below,
    non_finite,
    rms_over,
    true_error_mm,
)

from ccr_common import topics
from rehearsal_graph import report_times, running, stamp_ns

REASON = unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

INTRUDER = Path(__file__).resolve().parent / "intruder.py"
CUT = 2.0  # s, the capture link's cut
#: s, the bus host's: longer than the driver's torque-off timeout, and than the 3 s a blocking
#: send on a host without its link waits (launch_file.NON_BLOCKING_TRANSPORTS)
BUS_CUT = 5.0
#: s, the error is back under 2 mm within this of the capture link's return
RECOVERY = 3.0


@pytest.fixture(scope="module")
def net() -> Iterator[Network]:
    with Network("ccrd", ["capture", "control", "bus", "laptop"]) as n:
        yield n
    assert not n.leftovers()


@pytest.fixture(scope="module")
def graph(net: Network, tmp_path_factory: pytest.TempPathFactory,
          ros_domain_id: int) -> Iterator[SplitRehearsal]:
    yield from running(SplitRehearsal(net, tmp_path_factory.mktemp("split")))


def _report(what: str, **times: float) -> None:
    report_times("distributed", what, **times)


def _increasing(stamps: list[int]) -> None:
    """Applied command stamps strictly increase: no command applied twice, none older."""
    bad = [(a, b) for a, b in zip(stamps, stamps[1:], strict=False) if b <= a]
    assert not bad, f"{len(bad)} applied commands not newer than the one before: {bad[:3]}"


def test_the_loop_closes_across_three_hosts(graph: SplitRehearsal) -> None:
    g = graph
    for host in ("capture", "control", "bus"):
        out = g.launches[host].output()
        assert f"[launch] hosts {host} of" in out and "discovery SUBNET" in out, out[-2000:]
        assert "peers on other hosts seen after" in out, out[-2000:]
    t0 = time.monotonic()
    g.wait(lambda: time.monotonic() - t0 >= 10.0, 30.0, "10 s of the loop")
    time.sleep(1.5)  # flushed
    wall_ns = time.time_ns()
    n, k, lat = answered(g.bags[0], wall_ns - 11_000_000_000, wall_ns - 1_000_000_000)
    assert n >= 100, n  # 25 Hz over 10 s, the capture at half its rate or more
    fraction = k / n
    p = [lat[min(len(lat) - 1, int(q * len(lat)))] for q in (0.5, 0.99)] if lat else [math.nan] * 2
    print(f"\n[distributed] split over 3 hosts: {k} of {n} midpoints answered "
          f"({100 * fraction:.1f} %), midpoint-to-command latency p50 {p[0]:.1f} ms, "
          f"p99 {p[1]:.1f} ms, max {max(lat, default=math.nan):.1f} ms")
    assert fraction >= 0.99, (k, n)
    # the driver on the bus host applies the commands from the control host
    applied = g.applied_stamps(t0)
    assert len(applied) >= 100, len(applied)
    _increasing([s for _, s in applied])
    g.assert_no_nan()


def test_capture_link_cut_for_2_s(graph: SplitRehearsal) -> None:
    g = graph
    before = g.applied_stamps()
    wall_cut = time.time_ns()
    t_cut = g.net.cut("capture")
    try:
        t_hold = g.wait(lambda: (b := g.driver_bus(t_cut)) is not None
                        and b["holding"] == "True", 5.0, "the driver holding")
        t_off = g.wait(lambda: len(s := g.torque(t_cut + TORQUE_OFF_TIMEOUT)) == 3
                       and all(v == "0" for v in s.values()), 5.0, "torque off")
        while time.monotonic() < t_cut + CUT:
            time.sleep(0.01)
    finally:
        t_back = g.net.restore("capture")
        wall_back = time.time_ns()
    # the bridge withheld: no midpoint reached the controller from the cut to the return
    mids = [t for t, _ in g.got("control", topics.MIDPOINT, t_cut + 0.1)]
    assert not [t for t in mids if t < t_back], "midpoints during the cut"
    # the controller held: it said so, and computed no new command
    assert any("holding the last command" in st.message for t, st in
               g.statuses("control", f"/{CONTROLLER}: control", t_cut) if t <= t_back)
    t_mid = g.wait(lambda: bool(g.got("control", topics.MIDPOINT, t_back)), 30.0,
                   "midpoints after the link returned")
    t_run = g.wait(lambda: g.running(t_back), 30.0, "the driver running again")
    t_ok = g.wait(lambda: g.error_mm(time.monotonic() - 1.0) < 2.0, 30.0,
                  "the error back under 2 mm")
    g.wait(lambda: time.monotonic() > t_back + RECOVERY + 2.0, 10.0, "the loop after the cut")
    # no stale command replayed. The driver's command_applied stamps are the capture stamps
    # of the midpoints the commands answer (system clock): none applied from the hold to the
    # return, and each one applied after the return answers a capture made after the cut
    # ended (the first marker frame the control host heard then), none from before the cut
    during = [s for t, s in g.applied_stamps(t_hold) if t < t_back]
    assert not during, f"{len(during)} commands applied while the capture link was down"
    after = g.applied_stamps(t_back)
    fresh = min(stamp_ns(m) for _, m in g.got("control", topics.MARKERS, t_back))
    assert after and min(s for _, s in after) >= fresh > wall_cut, (after[:1], fresh)
    _increasing([s for _, s in before + after])
    g.assert_applied_fresh(t_cut)
    assert COMMAND_TIMEOUT - 0.05 <= t_hold - t_cut <= COMMAND_TIMEOUT + 1.0
    assert TORQUE_OFF_TIMEOUT <= t_off - t_cut <= TORQUE_OFF_TIMEOUT + 1.5
    # back under 2 mm within RECOVERY s of the return: the loop's own (measured) error, its
    # median over 1 s, and the true midpoint's (the plant's, from the bag), its RMS over 1 s.
    # The loop's steady state is not far below (regulation: about 1.8 mm RMS true, on one
    # host as on three, tests/distributed/measure_split.py), hence RMS and median
    assert t_ok - t_back <= RECOVERY, t_ok - t_back
    tp, err = true_error_mm(g.bags[0])
    tb, tc = 1e-9 * wall_back, 1e-9 * wall_cut
    true_ok = first_rms_below(tp, err, tb, 2.0) - tb
    assert true_ok <= RECOVERY, true_ok
    g.assert_no_nan()
    assert not non_finite(g.bags[0])  # no NaN on any topic the control host recorded
    n = g.assert_bag_holds(g.bags[0], g.recording_since + 1.0, time.monotonic() - 2.0)
    _report("capture link cut 2 s", hold=t_hold - t_cut, torque_off=t_off - t_cut,
            midpoints_back=t_mid - t_back, driver_running=t_run - t_back,
            error_under_2mm=t_ok - t_back, true_error_under_2mm=true_ok)
    print(f"[distributed] first command applied after the return answers a capture "
          f"{1e-9 * (min(s for _, s in after) - wall_back):+.3f} s from the return; true "
          f"error RMS over 1 s: {rms_over(tp, err, tc - 1.0):.2f} mm before the cut, "
          f"{rms_over(tp, err, tb):.2f} mm just after the return, "
          f"{rms_over(tp, err, tb + RECOVERY):.2f} mm {RECOVERY:g} s after it; the control "
          f"host's bag holds all {n} checked messages it heard")


def test_bus_link_cut_the_driver_holds_then_turns_torque_off_by_itself(
        graph: SplitRehearsal) -> None:
    g = graph
    t_cut = g.net.cut("bus")
    try:
        t_hold = g.wait(lambda: (b := g.driver_bus(t_cut)) is not None
                        and b["holding"] == "True", 5.0, "the driver holding",
                        hosts=("bus",))
        t_off = g.wait(lambda: len(s := g.torque(t_cut + TORQUE_OFF_TIMEOUT)) == 3
                       and all(v == "0" for v in s.values()), 5.0, "torque off",
                       hosts=("bus",))
        while time.monotonic() < t_cut + BUS_CUT:
            time.sleep(0.01)
        # nothing reached the driver meanwhile: it applied nothing after its hold
        assert not [t for t, _ in g.applied_stamps(t_hold + 0.1)]
    finally:
        t_back = g.net.restore("bus")
    t_run = g.wait(lambda: g.running(t_back) and all(
        v == "1" for v in g.torque(t_back).values()), 30.0, "torque back on, running")
    _increasing([s for _, s in g.applied_stamps()])
    # the controller's reliable writer resends what it kept from the cut once the link is
    # back: none of it is applied
    g.wait(lambda: time.monotonic() > t_run + 1.0, 5.0, "the loop after the cut")
    assert g.assert_applied_fresh(t_cut) > 10
    g.assert_no_nan()
    # by its own timeouts, while its host was cut off
    assert COMMAND_TIMEOUT - 0.05 <= t_hold - t_cut <= COMMAND_TIMEOUT + 1.0
    assert TORQUE_OFF_TIMEOUT <= t_off - t_cut <= TORQUE_OFF_TIMEOUT + 1.5
    # the cut-off host's nodes went on publishing there throughout (the emulator every 0.5 s,
    # the driver every 0.2 s): none waited in a send to the hosts it could not reach
    gaps = {}
    for name in (EMULATOR, DRIVER):
        heard = [t_cut] + sorted({t for t, _ in g.statuses("bus", f"/{name}: ", t_cut)
                                  if t <= t_back}) + [t_back]
        gaps[name] = max(b - a for a, b in zip(heard, heard[1:], strict=False))
    assert all(gap < 1.5 for gap in gaps.values()), gaps
    _report(f"bus link cut {BUS_CUT:g} s", hold=t_hold - t_cut, torque_off=t_off - t_cut,
            running_again=t_run - t_back,
            **{f"longest_silence_{n}": gap for n, gap in gaps.items()})


def test_a_second_command_publisher_on_another_host_is_refused_by_name(
        net: Network, graph: SplitRehearsal) -> None:
    g = graph
    t_start = time.monotonic()
    intruder = net.start("laptop", [sys.executable, INTRUDER, "--max-seconds", "60",
                                    "--watch-node", DRIVER],
                         name="intruder", extra_env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    try:
        # the intruder and the driver know each other's endpoints: from then on the driver
        # can tell (DDS takes up to its 3 s announcement period to get there: a new
        # participant misses the answers to its first announcement)
        m = intruder.wait_for_output(r"SEES (\d+\.\d+)", timeout=60)
        t_known = float(m.group(1))

        def refused() -> bool:
            b = g.driver_bus(t_start)
            return (b is not None and b["_level"] == "2" and b["holding"] == "True"
                    and "laptop_controller" in b["_message"] and CONTROLLER in b["_message"])
        t_err = g.wait(refused, 30.0, "the driver's ERROR naming both publishers")
        time.sleep(1.0)
        assert not [s for t, s in g.applied_stamps(t_err + 0.3)], "commands applied"
    finally:
        intruder.kill()
    t_gone = time.monotonic()
    t_run = g.wait(lambda: g.running(t_gone), 30.0, "the driver running again")
    applied = [s for _, s in g.applied_stamps()]
    _increasing(applied)
    # not one of the intruder's commands was applied, before the ERROR either
    sent = {int(v) for v in re.findall(r"^SENT (\d+)$", intruder.output(), re.M)}
    assert sent and not sent & set(applied), len(sent & set(applied))
    g.assert_applied_fresh(t_start)
    print(f"\n[distributed] second publisher: driver and intruder matched "
          f"{t_known - t_start:.2f} s after the intruder started; ERROR naming both "
          f"{t_err - t_known:+.2f} s after that ({t_err - t_start:.2f} s after the start); "
          f"none of its {len(sent)} commands applied; running again "
          f"{t_run - t_gone:.2f} s after it left")
    assert t_err - t_known <= 1.0


def test_a_restart_of_the_control_hosts_nodes(graph: SplitRehearsal) -> None:
    g = graph
    first = g.launches["control"]
    t_stop = time.monotonic()
    first.send_signal_group(signal.SIGINT)
    assert first.wait(60.0) == 0, first.output()[-3000:]
    t_off = g.wait(lambda: len(s := g.torque(t_stop + TORQUE_OFF_TIMEOUT)) == 3
                   and all(v == "0" for v in s.values()), 30.0, "torque off",
                   hosts=("capture", "bus"))
    g.start("control")
    t_start = time.monotonic()
    t_run = g.wait(lambda: g.running(time.monotonic() - 1.0) and all(
        v == "1" for v in g.torque(time.monotonic() - 1.0).values()), 180.0,
        "the loop closed again")
    _increasing([s for _, s in g.applied_stamps()])
    g.assert_no_nan()
    assert g.bags[0].exists() and g.bags[1].exists()
    for bag in g.bags:
        assert not non_finite(bag), bag.name
    _report("control host restart", torque_off=t_off - t_stop,
            loop_closed_after_start=t_run - t_start)
    bus = g.driver_bus(time.monotonic() - 1.0)
    assert bus is not None and int(bus["_level"]) < 2 and bus["state"] == "running", bus
