"""The rig loop's latency on each of the stamps' clocks (loop_latency.py through bag_clock.py),
on bags written through BagWriter and read back through the real MCAP reader: stamps on the
system clock (the rig, the rehearsal) with and without /clock, and stamps on sim time under a
simulator slower than real time."""

from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from ccr_bringup.bag_writer import BagWriter
from ccr_bringup.loop_latency import latency_table, loop_latency
from ccr_common import stamps

WALL0 = 1_700_000_000_000_000_000  # ns, the publishers' wall clock at the bag's start
PERIOD_NS = 40_000_000  # the rig's 25 Hz
FRAMES = 50
UNANSWERED = {k for k in range(FRAMES) if k % 5 == 2}  # midpoints the controller skipped
LATE = 10  # the frame whose command comes 42 ms after its midpoint
#: wall ns after the capture instant at which each hop publishes
FRAME_NS, MIDPOINT_NS, COMMAND_NS, APPLIED_NS = 5_000_000, 8_000_000, 20_000_000, 23_000_000
LATE_COMMAND_NS = 50_000_000


def _write(path: Path, stamp_clock: str, rtf: float = 1.0, clock: bool = True) -> None:
    """A 25 Hz loop of FRAMES frames: each hop published its wall delay after the capture
    instant, stamped with that instant on the system clock or on sim time (sim time running
    at rtf x the wall clock, /clock every 10 ms of it); the applied time on the stamps' clock;
    a LoopTiming per update, the last reporting the skipped midpoints."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock

    from ccr_msgs.msg import CommandApplied, LoopTiming, MarkerArray, TendonCommand

    def wall(sim_ns: int) -> int:
        return WALL0 + round(sim_ns / rtf)

    def stamp_of(sim_ns: int) -> int:
        return wall(sim_ns) if stamp_clock == "system" else sim_ns

    def on_stamp_clock(wall_ns: int) -> int:  # a wall delay as the stamps' clock counts it
        return wall_ns if stamp_clock == "system" else round(wall_ns * rtf)

    def put(w: BagWriter, topic: str, type_name: str, msg, publish_ns: int) -> None:
        w.write(topic, type_name, serialize_message(msg), publish_ns + 100, publish_ns)

    with BagWriter(path) as w:
        if clock:
            for j in range(FRAMES * 4 + 8):
                c = Clock()
                stamps.set_ns(c.clock, 10_000_000 * j)
                put(w, "/clock", "rosgraph_msgs/msg/Clock", c, wall(10_000_000 * j))
        skipped = 0
        for k in range(FRAMES):
            sim_ns = k * PERIOD_NS
            t0, st = wall(sim_ns), stamp_of(sim_ns)
            frame = MarkerArray()
            stamps.set_ns(frame.header.stamp, st)
            put(w, "/ccr/vicon/markers", "ccr_msgs/msg/MarkerArray", frame, t0 + FRAME_NS)
            mid = PointStamped()
            stamps.set_ns(mid.header.stamp, st)
            put(w, "/ccr/midpoint", "geometry_msgs/msg/PointStamped", mid, t0 + MIDPOINT_NS)
            if k in UNANSWERED:
                skipped += 1
                continue
            late = LATE_COMMAND_NS - COMMAND_NS if k == LATE else 0
            cmd = TendonCommand()
            stamps.set_ns(cmd.header.stamp, st)
            put(w, "/ccr/tendon_command", "ccr_msgs/msg/TendonCommand", cmd,
                t0 + COMMAND_NS + late)
            applied = CommandApplied()
            stamps.set_ns(applied.header.stamp, st)
            stamps.set_ns(applied.applied, st + on_stamp_clock(APPLIED_NS + late))
            put(w, "/ccr/command_applied", "ccr_msgs/msg/CommandApplied", applied,
                t0 + APPLIED_NS + late)
            timing = LoopTiming()
            stamps.set_ns(timing.header.stamp, st)
            timing.skipped_inputs = skipped
            put(w, "/ccr/loop_timing", "ccr_msgs/msg/LoopTiming", timing,
                t0 + COMMAND_NS + late + 1000)


def _ms(ns: int) -> float:
    return 1e-6 * ns


@pytest.mark.parametrize("clock", [True, False])
def test_system_stamps_give_each_hop_from_the_publish_times(tmp_path: Path, clock: bool) -> None:
    """Stamps on the system clock, with or without a /clock beside them: every hop is the
    difference of publish times, capture -> frame the frame's publish time minus its stamp."""
    bag = tmp_path / "rig.mcap"
    _write(bag, "system", clock=clock)
    lat = loop_latency(bag)
    assert lat is not None and lat.stamp_clock == "system"
    assert (lat.midpoints, lat.answered, lat.late_updates) == (
        FRAMES, FRAMES - len(UNANSWERED), 1)
    assert lat.skipped_inputs == len(UNANSWERED)
    answered = FRAMES - len(UNANSWERED)
    hops = {h.label: h for h in lat.hops}
    assert hops["capture -> frame"].samples == FRAMES
    assert hops["capture -> frame"].p50 == pytest.approx(_ms(FRAME_NS), abs=1e-9)
    assert hops["frame -> midpoint"].p50 == pytest.approx(_ms(MIDPOINT_NS - FRAME_NS), abs=1e-9)
    mc = hops["midpoint -> command"]
    assert mc.samples == answered
    assert mc.p50 == pytest.approx(_ms(COMMAND_NS - MIDPOINT_NS), abs=1e-9)
    assert mc.max == pytest.approx(_ms(LATE_COMMAND_NS - MIDPOINT_NS), abs=1e-9)
    assert hops["command -> applied"].max == pytest.approx(_ms(APPLIED_NS - COMMAND_NS),
                                                           abs=1e-9)
    assert lat.applied_delay is not None and lat.applied_delay.samples == answered
    assert lat.applied_delay.p50 == pytest.approx(_ms(APPLIED_NS), abs=1e-9)
    assert lat.applied_delay.max == pytest.approx(_ms(APPLIED_NS + LATE_COMMAND_NS
                                                      - COMMAND_NS), abs=1e-9)
    assert f"{answered} of {FRAMES} midpoints answered" in lat.format()
    row = latency_table({"adaptive": lat}).splitlines()[2]
    assert row.split()[:3] == ["adaptive", f"{answered}/{FRAMES}", "80.0%"]


def test_sim_time_stamps_place_the_capture_hop_on_clock_sim_time(tmp_path: Path) -> None:
    """Stamps on sim time, the sim at half real time: capture -> frame is the frame's publish
    time on /clock's sim time minus its stamp (half the wall delay); the hops between
    publishers stay wall time; capture -> applied is on the stamps' clock."""
    bag = tmp_path / "sim_rig.mcap"
    _write(bag, "sim", rtf=0.5)
    lat = loop_latency(bag)
    assert lat is not None and lat.stamp_clock == "sim"
    hops = {h.label: h for h in lat.hops}
    assert hops["capture -> frame"].samples == FRAMES
    assert hops["capture -> frame"].p50 == pytest.approx(0.5 * _ms(FRAME_NS), abs=1e-6)
    assert hops["capture -> frame"].max == pytest.approx(0.5 * _ms(FRAME_NS), abs=1e-6)
    assert hops["midpoint -> command"].p50 == pytest.approx(_ms(COMMAND_NS - MIDPOINT_NS),
                                                            abs=1e-9)
    assert lat.late_updates == 1
    assert lat.applied_delay is not None
    assert lat.applied_delay.p50 == pytest.approx(0.5 * _ms(APPLIED_NS), abs=1e-6)
    assert "(sim stamps)" in lat.format()
