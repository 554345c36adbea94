"""The rig loop's latency from a bag (loop_latency.py): each hop from the publish times of the
messages of one stamp, on bags written through BagWriter and read back through the real MCAP
reader, with known delays per hop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from ccr_bringup.bag_writer import BagWriter
from ccr_bringup.loop_latency import latency_table, loop_latency
from ccr_common import stamps

WALL0 = 1_795_000_000_000_000_000  # ns: system-clock stamps, as on the rig and the rehearsal
MS = 1_000_000


def _write(path: Path, n: int = 50, late_every: int = 0, unanswered: tuple[int, ...] = (),
           float_stamps: bool = False, sim_stamps: bool = False) -> None:
    """Frames at 25 Hz stamped with their capture time; a frame published 2 ms after it, its
    midpoint 5 ms later, the command 3 + k % 4 ms later (45 ms for every late_every-th), the
    command_applied 1 ms after that with applied = its publish time; commands of the samples
    in `unanswered` missing; with float_stamps the command's stamp went through float seconds
    (off by 0.2 us, as an epoch time in a float); with sim_stamps every stamp is sim time from
    0, which /clock carries (a simulator's graph), the publish times still the wall clock's."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock

    from ccr_msgs.msg import CommandApplied, MarkerArray, TendonCommand

    def put(w, topic, type_name, msg, pub):
        w.write(topic, type_name, serialize_message(msg), pub + 100, pub)

    with BagWriter(path) as w:
        for k in range(n):
            wall = WALL0 + 40 * MS * k  # the capture's instant on the wall clock
            cap = 40 * MS * k if sim_stamps else wall  # its stamp
            c = Clock()
            stamps.set_ns(c.clock, 40 * MS * k)
            put(w, "/clock", "rosgraph_msgs/msg/Clock", c, wall)
            f = MarkerArray()
            stamps.set_ns(f.header.stamp, cap)
            put(w, "/ccr/vicon/markers", "ccr_msgs/msg/MarkerArray", f, wall + 2 * MS)
            m = PointStamped()
            stamps.set_ns(m.header.stamp, cap)
            put(w, "/ccr/midpoint", "geometry_msgs/msg/PointStamped", m, wall + 7 * MS)
            if k in unanswered:
                continue
            answer = wall + 7 * MS + (45 * MS if late_every and k % late_every == 0
                                     else (3 + k % 4) * MS)
            cmd = TendonCommand()
            stamp = cap + (200 if float_stamps and k % 2 else 0)
            stamps.set_ns(cmd.header.stamp, stamp)
            put(w, "/ccr/tendon_command", "ccr_msgs/msg/TendonCommand", cmd, answer)
            if k % 5 == 0:  # a held command sent again: the first one answered
                put(w, "/ccr/tendon_command", "ccr_msgs/msg/TendonCommand", cmd,
                    answer + 100 * MS)
            a = CommandApplied()
            stamps.set_ns(a.header.stamp, stamp)
            stamps.set_ns(a.applied, answer - wall + cap + MS)  # on the stamps' clock
            put(w, "/ccr/command_applied", "ccr_msgs/msg/CommandApplied", a, answer + MS)


def test_each_hop_is_the_difference_of_its_publish_times(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    _write(bag)
    lat = loop_latency(bag)
    assert lat is not None and lat.stamp_clock == "system"
    assert (lat.midpoints, lat.answered, lat.late_updates) == (50, 50, 0)
    assert lat.hop("capture -> frame").p50 == pytest.approx(2.0)
    assert lat.hop("frame -> midpoint").max == pytest.approx(5.0)
    mc = lat.hop("midpoint -> command")
    assert mc.samples == 50 and mc.max == pytest.approx(6.0)
    assert mc.p50 == pytest.approx(np.percentile([3 + k % 4 for k in range(50)], 50))
    assert lat.hop("command -> applied").p99 == pytest.approx(1.0)
    # capture -> applied as the applier reports it: 7 + (3..6) + 1 ms
    assert lat.applied_delay is not None and lat.applied_delay.max == pytest.approx(14.0)
    text = lat.format()
    assert "50 of 50 midpoints answered (100.0 %)" in text and "midpoint -> command" in text
    assert "100.0%" in latency_table({"adaptive": lat})


def test_late_and_unanswered_updates_are_counted_and_float_stamps_still_match(
        tmp_path: Path) -> None:
    bag = tmp_path / "late.mcap"
    _write(bag, late_every=10, unanswered=(20, 21, 22), float_stamps=True)
    lat = loop_latency(bag)
    assert lat is not None
    assert (lat.midpoints, lat.answered) == (50, 47)
    assert lat.late_updates == 4  # k = 0, 10, 30, 40 (20 is unanswered)
    assert lat.hop("midpoint -> command").max == pytest.approx(45.0, abs=0.01)
    assert lat.answered_fraction == pytest.approx(47 / 50)


def test_sim_time_stamps_are_placed_on_clocks_sim_time(tmp_path: Path) -> None:
    """A simulator's graph: the capture hop needs the publish time on /clock's sim time; the
    other hops are differences of publish times either way."""
    bag = tmp_path / "sim.mcap"
    _write(bag, sim_stamps=True)
    lat = loop_latency(bag)
    assert lat is not None and lat.stamp_clock == "sim"
    assert lat.hop("capture -> frame").p50 == pytest.approx(2.0, abs=1e-3)
    assert lat.hop("midpoint -> command").max == pytest.approx(6.0)
    assert lat.applied_delay.max == pytest.approx(14.0)


def test_a_bag_without_midpoints_has_no_loop_latency(tmp_path: Path) -> None:
    from rosgraph_msgs.msg import Clock

    bag = tmp_path / "lockstep.mcap"
    with BagWriter(bag) as w:
        w.write("/clock", "rosgraph_msgs/msg/Clock", serialize_message(Clock()), WALL0, WALL0)
    assert loop_latency(bag) is None
