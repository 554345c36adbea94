"""ccr_player in its own process, replaying a bag to subscribers in the test process."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from geometry_msgs.msg import PointStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from ccr_bringup.bag_writer import BagWriter
from ccr_common.stamps import to_ns

T0 = 1_800_000_000_000_000_000  # log times in ns (a system-time recording)
N = 11
STEP_NS = 100_000_000  # 0.1 s: the bag spans 1.0 s
TIMEOUT = 30.0
#: the player waits for the test's subscribers, then a short discovery margin
PLAY = {"wait_for_subscribers": 1, "wait_timeout": 20.0, "start_delay": 0.3}


def make_bag(path: Path) -> Path:
    with BagWriter(path) as w:
        for i in range(N):
            m = PointStamped()
            m.header.stamp.sec = 1000 + i
            m.point.x = float(i)
            w.write("/ccr/midpoint", "geometry_msgs/msg/PointStamped", serialize_message(m),
                    T0 + i * STEP_NS)
            # a recorded /clock with values unlike the log times: never replayed with
            # publish_clock, which derives /clock from the log times instead
            c = Clock()
            c.clock.sec = 42
            c.clock.nanosec = i
            w.write("/clock", "rosgraph_msgs/msg/Clock", serialize_message(c),
                    T0 + i * STEP_NS + 1)
    return path


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    return make_bag(tmp_path / "replay.mcap")


def replay(launch, peer, bag: Path, **params) -> tuple[list[tuple[float, PointStamped]], float]:
    """The midpoints heard (all, in order, bytes as recorded) and the wall time the player's
    pass took by its own clock (its log line)."""
    proc = launch("ccr_player", {"input": str(bag), "topics": "/ccr/*", **PLAY, **params},
                  ready=False)
    assert proc.wait(timeout=TIMEOUT) == 0, proc.output()
    peer.wait_for(lambda: len(peer.got("/ccr/midpoint")) >= N, 10.0, f"{N} midpoints")
    got = peer.got("/ccr/midpoint")
    assert [m.point.x for _, m in got] == [float(i) for i in range(N)]  # all, in order
    assert [m.header.stamp.sec for _, m in got] == [1000 + i for i in range(N)]  # bytes as sent
    passes = re.findall(rf"pass 1: {N} messages in ([0-9.]+) s", proc.output())
    assert len(passes) == 1, proc.output()
    return got, float(passes[0])


def test_replay_is_paced_by_the_log_times_scaled_by_rate(launch, peer, bag) -> None:
    """The player publishes no message before its time (log time / rate after the first), so
    its pass lasts at least the bag's span over the rate, however loaded the machine: a player
    that ignored the pacing would be done at once, one that ignored the rate in 1.0 s. How
    closely it keeps the schedule is test_cores' (a fake clock), not a wall-clock window's."""
    span = (N - 1) * STEP_NS * 1e-9
    peer.record(PointStamped, "/ccr/midpoint")
    _, wall = replay(launch, peer, bag)
    assert wall >= span
    peer.messages["/ccr/midpoint"].clear()
    _, slow = replay(launch, peer, bag, rate=0.5)
    assert slow >= span / 0.5


def test_publish_clock_follows_the_log_times(launch, peer, bag) -> None:
    peer.record(PointStamped, "/ccr/midpoint")
    peer.record(Clock, "/clock")
    replay(launch, peer, bag, publish_clock=True)
    peer.wait_for(lambda: any(to_ns(c.clock) == T0 + (N - 1) * STEP_NS
                              for _, c in peer.got("/clock")), 10.0, "the last clock tick")
    ns = [to_ns(c.clock) for _, c in peer.got("/clock")]
    assert all(v >= T0 for v in ns), "a recorded /clock (42 s) was replayed"
    assert ns == sorted(ns) and ns[0] == T0 and ns[-1] == T0 + (N - 1) * STEP_NS
    assert len(ns) >= 30  # ticks between the messages too (clock_period 0.01 s)
    for i in range(N):
        assert T0 + i * STEP_NS in ns


def test_missing_or_corrupt_bag_exits_2_naming_it(launch, tmp_path) -> None:
    missing = tmp_path / "missing.mcap"
    proc = launch("ccr_player", {"input": str(missing)}, ready=False)
    assert proc.wait(timeout=TIMEOUT) == 2
    assert str(missing) in proc.output()
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 64)  # right magic, garbage after it
    proc = launch("ccr_player", {}, ready=False, args=(str(junk),))
    assert proc.wait(timeout=TIMEOUT) == 2
    assert f"{junk}: corrupt or torn" in proc.output()


def test_bad_parameter_exits_2_naming_it(launch, bag) -> None:
    proc = launch("ccr_player", {"input": str(bag), "rate": -2.0}, ready=False)
    assert proc.wait(timeout=TIMEOUT) == 2
    assert "parameter 'rate'" in proc.output()
