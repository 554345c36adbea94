"""ROS-free cores: recorder/player parameters, topic selection, QoS choice, replay schedule."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pytest

from ccr_bringup.bag_reader import BagReader
from ccr_bringup.bag_writer import BagWriter
from ccr_bringup.recording import (
    QosChoice,
    RecorderParams,
    TopicFilter,
    choose_qos,
    resolve_patterns,
)
from ccr_bringup.replay import PlayerParams, Replayer, open_bag, replay_topics
from ccr_common.params import ParameterError

T0 = 5_000_000_000


def test_recorder_parameters_defaults_and_errors_name_the_parameter() -> None:
    p = RecorderParams.from_mapping({})
    assert p.topics == ("ccr/*", "/clock", "/diagnostics") and p.exclude == ()
    when = dt.datetime(2026, 1, 2, 3, 4, 5, tzinfo=dt.UTC)
    assert p.output_path(when) == Path("bags/ccr_20260102_030405.mcap")
    assert RecorderParams.from_mapping({"exclude": "/ccr/vicon/*, /ccr/x"}).exclude == (
        "/ccr/vicon/*", "/ccr/x")
    bad = [({"flush_period": 0.0}, "flush_period"), ({"compression": "gzip"}, "compression"),
           ({"topics": ["~/ccr/*"]}, "topics"), ({"topics": ""}, "topics"),
           ({"depth": 2.5}, "depth"), ({"flush_perod": 1.0}, "flush_perod"),
           ({"discovery_period": "fast"}, "discovery_period")]
    for given, name in bad:
        with pytest.raises(ParameterError, match=name):
            RecorderParams.from_mapping(given)
    RecorderParams.from_mapping({"use_sim_time": True})  # rclpy's own: accepted


def test_topic_filter_globs_span_namespaces() -> None:
    f = TopicFilter(["/ccr/*", "/clock"], ["/ccr/vicon/*"])
    assert f("/ccr/midpoint") and f("/ccr/a/b/c") and f("/clock")
    assert not f("/ccr/vicon/markers") and not f("/rosout") and not f("/clockwork")


def test_relative_patterns_are_the_recorders_namespace_and_names_follow_remaps() -> None:
    default = RecorderParams.from_mapping({}).topics
    assert resolve_patterns(default, "/") == ("/ccr/*", "/clock", "/diagnostics")
    remapped = {"/clock": "/rig2/clock"}
    got = resolve_patterns(default, "/rig2", lambda n: remapped.get(n, n))
    assert got == ("/rig2/ccr/*", "/rig2/clock", "/diagnostics")
    f = TopicFilter(got, resolve_patterns(["ccr/vicon/*"], "/rig2"))
    assert f("/rig2/ccr/midpoint") and f("/rig2/clock") and f("/diagnostics")
    assert not f("/ccr/midpoint") and not f("/rig3/ccr/midpoint") and not f("/clock")
    assert not f("/rig2/ccr/vicon/markers")


def test_qos_choice_hears_every_publisher() -> None:
    assert choose_qos([]) == QosChoice(True, False)
    assert choose_qos([("reliable", "volatile")] * 2) == QosChoice(True, False)
    assert choose_qos([("reliable", "volatile"), ("best_effort", "volatile")]) == QosChoice(
        False, False)
    assert choose_qos([("reliable", "transient_local")]) == QosChoice(True, True)
    assert choose_qos([("reliable", "transient_local"), ("reliable", "volatile")]).transient_local \
        is False


def test_player_parameters() -> None:
    with pytest.raises(ParameterError, match="input"):
        PlayerParams.from_mapping({})
    for given, name in [({"rate": -1.0}, "rate"), ({"start_offset": -0.5}, "start_offset"),
                        ({"loop": "yes"}, "loop"), ({"topics": ["~x"]}, "topics"),
                        ({"wait_for_subscribers": -1}, "wait_for_subscribers")]:
        with pytest.raises(ParameterError, match=name):
            PlayerParams.from_mapping({"input": "a.mcap", **given})


class FakeTime:
    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t

    def sleep(self, dt_s: float) -> None:
        assert dt_s > 0
        self.t += dt_s


def make_bag(path: Path) -> Path:
    with BagWriter(path) as w:
        for i in range(6):  # 0.2 s apart; /clock recorded too
            w.write("/ccr/a", "std_msgs/msg/String", bytes([0, 1, 0, 0, 2, 0, 0, 0, 65 + i, 0]),
                    T0 + i * 200_000_000)
            w.write("/clock", "rosgraph_msgs/msg/Clock", bytes(12), T0 + i * 200_000_000 + 1)
    return path


def play(path: Path, **params):
    p = PlayerParams.from_mapping({"input": str(path), **params})
    reader, summary = open_bag(p)
    ft = FakeTime()
    sent: list[tuple[float, str, bytes]] = []
    ticks: list[tuple[float, int]] = []
    r = Replayer(reader, summary, p, replay_topics(summary, p),
                 lambda topic, data: sent.append((ft.t - 100.0, topic, data)),
                 (lambda ns: ticks.append((ft.t - 100.0, ns))) if p.publish_clock else None,
                 now=ft.now, sleep=ft.sleep)
    res = r.play_once()
    return res, sent, ticks


def test_replay_keeps_relative_timing_scaled_by_rate(tmp_path: Path) -> None:
    bag = make_bag(tmp_path / "a.mcap")
    res, sent, _ = play(bag)
    a = [(t, d) for t, topic, d in sent if topic == "/ccr/a"]
    assert [d[8] for _, d in a] == [65 + i for i in range(6)]
    assert [t for t, _ in a] == pytest.approx([0.2 * i for i in range(6)], abs=1e-6)
    assert res.published == 12 and {t for _, t, _ in sent} == {"/ccr/a", "/clock"}
    _, fast, _ = play(bag, rate=2.0, topics="/ccr/*")
    assert [t for t, *_ in fast] == pytest.approx([0.1 * i for i in range(6)], abs=1e-6)
    _, late, _ = play(bag, start_offset=0.5, topics=["/ccr/a"])
    assert [d[8] for _, _, d in late] == [65 + 3, 65 + 4, 65 + 5]
    assert [t for t, *_ in late] == pytest.approx([0.1, 0.3, 0.5], abs=1e-6)


def test_replay_clock_follows_log_time_and_skips_the_recorded_clock(tmp_path: Path) -> None:
    bag = make_bag(tmp_path / "a.mcap")
    res, sent, ticks = play(bag, publish_clock=True, clock_period=0.05)
    assert {t for _, t, _ in sent} == {"/ccr/a"}
    values = [ns for _, ns in ticks]
    assert values == sorted(values) and len(set(values)) == len(values)
    assert values[0] == T0 and values[-1] == T0 + 1_000_000_000
    for i in range(6):  # each message's own log time is ticked before it goes out
        assert T0 + i * 200_000_000 in values
    for wall, ns in ticks:  # and in between the clock runs with wall time
        assert (ns - T0) * 1e-9 == pytest.approx(wall, abs=1e-6)
    assert res.clock_ticks == len(ticks) >= 20


def test_replay_selects_a_namespaced_bags_topics_by_relative_name(tmp_path: Path) -> None:
    """A bag recorded in /rig2: `ccr/*` selects its graph topics, the recorded /rig2/clock is
    its clock (left out when the player makes its own), absolute patterns match as recorded."""
    path = tmp_path / "rig2.mcap"
    with BagWriter(path) as w:
        for topic in ("/rig2/ccr/a", "/rig2/ccr/b", "/rig2/clock", "/diagnostics"):
            w.write(topic, "std_msgs/msg/String", bytes([0, 1, 0, 0, 1, 0, 0, 0, 0]), T0)
    summary = BagReader(path).summary()

    def chosen(**params) -> set[str]:
        return set(replay_topics(summary, PlayerParams.from_mapping({"input": "x", **params})))
    assert chosen(topics="ccr/*") == {"/rig2/ccr/a", "/rig2/ccr/b"}
    assert chosen(topics="ccr/b, /diagnostics") == {"/rig2/ccr/b", "/diagnostics"}
    assert chosen(topics="/ccr/*") == set()  # absolute: as recorded
    assert chosen(publish_clock=True) == {"/rig2/ccr/a", "/rig2/ccr/b", "/diagnostics"}


def test_replay_of_nothing_selected(tmp_path: Path) -> None:
    bag = make_bag(tmp_path / "a.mcap")
    res, sent, _ = play(bag, topics="/nothing")
    assert res.published == 0 and sent == []
    assert BagReader(bag).summary().message_count == 12
