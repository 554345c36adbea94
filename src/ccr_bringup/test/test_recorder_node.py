"""ccr_recorder in its own process, recording a scripted publisher in the test process."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from ccr_bringup.bag_reader import BagReader
from ccr_common.stamps import set_ns
from ccr_msgs.msg import PlantState, TendonCommand

READY_TIMEOUT = 30.0
FAST = {"discovery_period": 0.2, "flush_period": 0.2, "diagnostics_period": 0.2}


def start_recorder(launch, tmp_path: Path, **params):
    path = tmp_path / "run.mcap"
    return launch("ccr_recorder", {"output": str(path), **FAST, **params}), path


def recorder_diag(peer) -> dict[str, str]:
    """Key-values of the recorder's newest /diagnostics status ({} before the first)."""
    return peer.newest_status("/ccr_recorder: ")


def wait_counts(peer, counts: dict[str, int], timeout: float = 20.0,
                flushed: bool = False) -> None:
    def done() -> bool:
        d = recorder_diag(peer)
        return (all(d.get(f"count {t}") == str(n) for t, n in counts.items())
                and (not flushed or d.get("unflushed") == "0"))
    peer.wait_for(done, timeout, f"recorder counts {counts} (last: {recorder_diag(peer)})")


def wait_matched(peer, pubs, timeout: float = 20.0) -> None:
    peer.wait_for(lambda: all(p.get_subscription_count() >= 1 for p in pubs), timeout,
                  "the recorder to subscribe every topic")


def point(i: int) -> PointStamped:
    m = PointStamped()
    m.header.stamp.sec = i
    m.header.frame_id = "world"
    m.point.x, m.point.y, m.point.z = float(i), -0.5 * i, 1e-3 * i
    return m


def command(i: int) -> TendonCommand:
    c = TendonCommand()
    c.names = ["u1", "u2", "u3"]
    c.tension = [float(i), -float(i), 0.25]
    c.saturated = [i % 2 == 0, False, True]
    return c


#: the two ways of taking messages: a callback per message, and every queue on a timer
TAKE_MODES = pytest.mark.parametrize("take_period", [0.0, 0.01], ids=["callbacks", "timer"])


@TAKE_MODES
def test_sigint_finishes_a_file_with_every_message(launch, peer, tmp_path,
                                                    take_period) -> None:
    peer.record(DiagnosticArray, "/diagnostics")
    proc, path = start_recorder(launch, tmp_path, take_period=take_period)
    reliable = peer.publisher(PointStamped, "/ccr/midpoint", reliable=True)
    best_effort = peer.publisher(TendonCommand, "/ccr/tendon_command", reliable=False)
    other = peer.publisher(String, "/elsewhere/chatter")
    wait_matched(peer, [reliable, best_effort])
    n = 60
    for i in range(n):
        reliable.publish(point(i))
        best_effort.publish(command(i))
        other.publish(String(data=f"not recorded {i}"))
        time.sleep(0.004)  # ~250 Hz: best effort must not overrun anything on a loaded host
    # a node started after the recorder: its topic is discovered and recorded too
    late = peer.publisher(PlantState, "/ccr/plant_state")
    wait_matched(peer, [late])
    m = 25
    for i in range(m):
        s = PlantState()
        s.q = [float(i), 2.0 * i]
        s.tension = [0.1 * i]
        late.publish(s)
        time.sleep(0.004)
    wait_counts(peer, {"/ccr/midpoint": n, "/ccr/tendon_command": n, "/ccr/plant_state": m})
    # each subscription's matched publishers (ccr-experiment starts a run on them)
    diag = recorder_diag(peer)
    assert [diag.get(f"publishers {t}") for t in
            ("/ccr/midpoint", "/ccr/tendon_command", "/ccr/plant_state")] == ["1", "1", "1"], diag
    proc.send_signal_group(signal.SIGINT)
    assert proc.wait(timeout=15.0) == 0, proc.output()
    assert "closed " in proc.output()

    reader = BagReader(path)
    assert reader.complete  # summary and index written
    summary = reader.summary()
    assert summary.topics["/ccr/midpoint"].count == n
    assert summary.topics["/ccr/tendon_command"].count == n
    assert summary.topics["/ccr/plant_state"].count == m
    assert "/elsewhere/chatter" not in summary.topics
    assert "/diagnostics" in summary.topics  # recorded by default
    assert summary.types()["/ccr/tendon_command"] == "ccr_msgs/msg/TendonCommand"
    offered = yaml.safe_load(summary.topics["/ccr/tendon_command"].qos)  # rosbag2's layout
    assert [q["reliability"] for q in offered] == ["best_effort"]
    assert {"history", "depth", "durability", "deadline", "liveliness_lease_duration",
            "avoid_ros_namespace_conventions"} <= set(offered[0])
    assert yaml.safe_load(summary.topics["/ccr/midpoint"].qos)[0]["reliability"] == "reliable"

    mids = [d.message for d in reader.messages(["/ccr/midpoint"], file_order=True)]
    assert [x.point.x for x in mids] == [float(i) for i in range(n)]  # all, in order
    assert [x.point.y for x in mids] == [-0.5 * i for i in range(n)]
    assert [x.header.stamp.sec for x in mids] == list(range(n))
    assert {x.header.frame_id for x in mids} == {"world"}
    cmds = [d.message for d in reader.messages(["/ccr/tendon_command"], file_order=True)]
    assert [list(c.tension) for c in cmds] == [[float(i), -float(i), 0.25] for i in range(n)]
    assert [list(c.saturated) for c in cmds] == [[i % 2 == 0, False, True] for i in range(n)]
    states = [d.message for d in reader.messages(["/ccr/plant_state"], file_order=True)]
    assert [list(s.q) for s in states] == [[float(i), 2.0 * i] for i in range(m)]
    log_times = [r.log_time for r in reader.raw_messages(["/ccr/*"], file_order=True)]
    assert log_times == sorted(log_times)  # receive times, system clock
    assert abs(log_times[-1] * 1e-9 - time.time()) < 120.0


def test_sigkill_leaves_a_readable_prefix(launch, peer, tmp_path) -> None:
    peer.record(DiagnosticArray, "/diagnostics")
    proc, path = start_recorder(launch, tmp_path, topics="/ccr/midpoint",
                                flush_messages=100000)
    pub = peer.publisher(PointStamped, "/ccr/midpoint")
    wait_matched(peer, [pub])
    n = 40
    for i in range(n):
        pub.publish(point(i))
    wait_counts(peer, {"/ccr/midpoint": n}, flushed=True)  # the flush timer wrote them
    proc.send_signal_group(signal.SIGKILL)
    proc.wait(timeout=10.0)
    reader = BagReader(path)
    assert not reader.complete  # no summary: the process never closed the file
    got = [d.message.point.x for d in reader.messages()]
    assert got == [float(i) for i in range(n)]
    assert reader.summary().topics["/ccr/midpoint"].count == n


def test_sigterm_also_finishes_the_file(launch, peer, tmp_path) -> None:
    peer.record(DiagnosticArray, "/diagnostics")
    proc, path = start_recorder(launch, tmp_path, topics=["/ccr/reference"])
    pub = peer.publisher(PointStamped, "/ccr/reference")
    wait_matched(peer, [pub])
    for i in range(7):
        pub.publish(point(i))
    wait_counts(peer, {"/ccr/reference": 7})
    proc.send_signal_group(signal.SIGTERM)
    assert proc.wait(timeout=15.0) == 0, proc.output()
    reader = BagReader(path)
    assert reader.complete
    assert [d.message.point.z for d in reader.messages()] == [1e-3 * i for i in range(7)]
    assert reader.summary().message_count == 7  # /diagnostics not among the topics asked for


def test_a_best_effort_publisher_joining_a_reliable_topic_is_heard(launch, peer,
                                                                   tmp_path) -> None:
    peer.record(DiagnosticArray, "/diagnostics")
    proc, path = start_recorder(launch, tmp_path, topics="/ccr/tip_poses")
    reliable = peer.publisher(PointStamped, "/ccr/tip_poses", reliable=True)
    wait_matched(peer, [reliable])
    for i in range(5):
        reliable.publish(point(i))
    wait_counts(peer, {"/ccr/tip_poses": 5})
    best_effort = peer.publisher(PointStamped, "/ccr/tip_poses", reliable=False)
    wait_matched(peer, [best_effort, reliable])  # re-subscribed best effort: hears both
    for i in range(5, 10):
        best_effort.publish(point(i))
        time.sleep(0.005)
    for i in range(10, 15):
        reliable.publish(point(i))
        time.sleep(0.005)
    wait_counts(peer, {"/ccr/tip_poses": 15})
    proc.send_signal_group(signal.SIGINT)
    assert proc.wait(timeout=15.0) == 0, proc.output()
    xs = [d.message.point.x for d in BagReader(path).messages(file_order=True)]
    assert xs == [float(i) for i in range(15)]
    assert "re-subscribing best effort" in proc.output()


@TAKE_MODES
def test_use_sim_time_logs_the_clock_time(launch, peer, tmp_path, take_period) -> None:
    peer.record(DiagnosticArray, "/diagnostics")
    proc, path = start_recorder(launch, tmp_path, topics="/ccr/midpoint,/clock",
                                use_sim_time=True, take_period=take_period)
    clock = peer.publisher(Clock, "/clock")
    pub = peer.publisher(PointStamped, "/ccr/midpoint")
    wait_matched(peer, [clock, pub])
    sim_ns = [100_000_000_000 + k * 10_000_000 for k in range(25)]  # 100 s + 10 ms steps

    def tick(k: int) -> None:
        c = Clock()
        set_ns(c.clock, sim_ns[k])
        clock.publish(c)

    for k in range(5):  # the recorder's clock is running before the first midpoint
        tick(k)
    wait_counts(peer, {"/clock": 5})
    for k in range(5, 25):
        tick(k)
        time.sleep(0.002)
        pub.publish(point(k))
        time.sleep(0.01)
    wait_counts(peer, {"/clock": 25, "/ccr/midpoint": 20})
    proc.send_signal_group(signal.SIGINT)
    assert proc.wait(timeout=15.0) == 0, proc.output()
    logs = [r.log_time for r in BagReader(path).raw_messages(["/ccr/midpoint"])]
    assert len(logs) == 20 and logs == sorted(logs)
    assert set(logs) <= set(sim_ns)  # sim time (a /clock value), not the system clock
    assert logs[-1] >= sim_ns[20]


@pytest.mark.parametrize(("params", "needle"), [
    ({"compression": "gzip"}, "parameter 'compression'"),
    ({"flush_perod": 1.0}, "parameter 'flush_perod': unknown parameter"),
    ({"topics": "~/ccr/*"}, "parameter 'topics'"),
])
def test_bad_parameters_are_refused_naming_them(launch, params, needle) -> None:
    proc = launch("ccr_recorder", params, ready=False)
    assert proc.wait(timeout=READY_TIMEOUT) == 2
    assert needle in proc.output()


@TAKE_MODES
def test_a_match_is_on_diagnostics_at_once(launch, peer, tmp_path, take_period) -> None:
    """The recorder's status comes when a subscription matches a publisher, not only once per
    diagnostics_period: ccr-experiment starts a run on it."""
    peer.record(DiagnosticArray, "/diagnostics")
    proc, _ = start_recorder(launch, tmp_path, diagnostics_period=120.0,
                             take_period=take_period)
    diag_sub = next(s for s in peer.node.subscriptions if s.topic_name == "/diagnostics")
    peer.wait_for(lambda: diag_sub.get_publisher_count() >= 1, 20.0,
                  "this node's /diagnostics to match the recorder's")
    pub = peer.publisher(PointStamped, "/ccr/midpoint")
    wait_matched(peer, [pub])
    peer.wait_for(lambda: recorder_diag(peer).get("publishers /ccr/midpoint") == "1", 10.0,
                  f"a status with the match (last: {recorder_diag(peer)})")
    proc.send_signal_group(signal.SIGINT)
    assert proc.wait(timeout=15.0) == 0, proc.output()
