"""BagWriter -> MCAP files that mcap's own reader and mcap_ros2's decoder read back exactly."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from ccr_bringup.bag_format import BagError
from ccr_bringup.bag_reader import BagReader
from ccr_bringup.bag_writer import BagWriter
from ccr_msgs.msg import MarkerArray, PlantState, TendonCommand

T0 = 1_700_000_000_000_000_000


def samples() -> list[tuple[str, str, object, int]]:
    out = []
    for i in range(5):
        m = PointStamped()
        m.header.stamp = Time(sec=100 + i, nanosec=250_000_000)
        m.header.frame_id = "world"
        m.point = Point(x=0.3146 + i, y=-0.0182 * i, z=0.3316)
        out.append(("/ccr/midpoint", "geometry_msgs/msg/PointStamped", m, T0 + i * 10_000_000))
    ps = PlantState()
    ps.q = [0.5 * k for k in range(16)]
    ps.qdot = [-1e-3 * k for k in range(16)]
    ps.midpoint = Point(x=1.0, y=2.0, z=3.0)
    ps.constraint_error = 1.25e-9
    ps.kinetic_energy = 0.001
    ps.potential_energy = -2.5
    ps.tension = [1.0, -2.0, 20.0]
    out.append(("/ccr/plant_state", "ccr_msgs/msg/PlantState", ps, T0 + 1))
    tc = TendonCommand()
    tc.names = ["u1", "u2", "u3"]
    tc.tension = [1.5, -20.0, 0.0]
    tc.displacement = [1e-4, 0.0, -2e-4]
    tc.saturated = [False, True, False]
    out.append(("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand", tc, T0 + 2))
    ma = MarkerArray()
    ma.names = ["tip1_a", "base_0"]
    ma.positions = [Point(x=0.1, y=0.2, z=0.3), Point(x=-1.0, y=0.0, z=4.5)]
    ma.occluded = [False, True]
    ma.frame_number = 123456789012
    out.append(("/ccr/vicon/markers", "ccr_msgs/msg/MarkerArray", ma, T0 + 3))
    out.append(("/clock", "rosgraph_msgs/msg/Clock", Clock(clock=Time(sec=7, nanosec=9)),
                T0 + 4))
    da = DiagnosticArray()
    da.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name="ccr_sim: simulation",
                                  message="behind", values=[KeyValue(key="rtf", value="0.9")])]
    out.append(("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", da, T0 + 5))
    return out


def write_samples(path: Path, **kwargs) -> list[tuple[str, str, object, int]]:
    data = samples()
    with BagWriter(path, **kwargs) as w:
        w.add_topic("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                    [{"history": "keep_last", "depth": 10, "reliability": "best_effort",
                      "durability": "volatile", "deadline": 5,
                      "avoid_ros_namespace_conventions": False}])
        for topic, type_name, msg, t in data:
            w.write(topic, type_name, serialize_message(msg), t, t - 1000)
    return data


def check_equal(decoded, msg) -> None:
    """Every field of a decoded message (SimpleNamespace) equals the rclpy message's."""
    for name in msg.get_fields_and_field_types():
        a, b = getattr(decoded, name), getattr(msg, name)
        if hasattr(b, "get_fields_and_field_types"):
            check_equal(a, b)
        elif isinstance(b, list | tuple) and b and hasattr(b[0], "get_fields_and_field_types"):
            assert len(a) == len(b)
            for x, y in zip(a, b, strict=True):
                check_equal(x, y)
        elif isinstance(b, bytes):  # rclpy gives a 'byte' field as bytes, the decoder an int
            assert a == b[0], name
        elif isinstance(b, list | tuple) or hasattr(b, "tolist"):
            assert list(a) == list(b), name
        else:
            assert a == b, name


def test_round_trip_through_the_mcap_reader(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    data = write_samples(path)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        got = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(got) == len(data)
    by_topic: dict[str, list] = {}
    for schema, channel, message, decoded in got:
        assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
        by_topic.setdefault(channel.topic, []).append((schema.name, message, decoded))
    for topic, type_name, msg, t in data:
        name, message, decoded = by_topic[topic].pop(0)
        assert name == type_name
        assert message.log_time == t and message.publish_time == t - 1000
        check_equal(decoded, msg)
    assert decoded.status[0].values[0].value == "0.9"
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 10
    assert summary.statistics.chunk_count >= 1
    chans = {c.topic: c for c in summary.channels.values()}
    assert len(chans) == 6  # one channel per topic
    qos = yaml.safe_load(chans["/ccr/tendon_command"].metadata["offered_qos_profiles"])
    assert qos == [{"history": "keep_last", "depth": 10, "reliability": "best_effort",
                    "durability": "volatile", "deadline": {"sec": 0, "nsec": 5},
                    "avoid_ros_namespace_conventions": False}]
    assert summary.chunk_indexes[0].compression == "zstd"
    with open(path, "rb") as f:  # chunk CRCs check out
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == 10


def test_bag_reader_summary_and_decoding(tmp_path: Path) -> None:
    path = tmp_path / "b.mcap"
    data = write_samples(path, compression="lz4")
    r = BagReader(path)
    assert r.complete
    s = r.summary()
    assert s.complete and s.message_count == 10
    assert s.topics["/ccr/midpoint"].count == 5
    assert s.types()["/ccr/vicon/markers"] == "ccr_msgs/msg/MarkerArray"
    assert (s.start_ns, s.end_ns) == (T0, T0 + 40_000_000)
    assert s.duration == pytest.approx(0.04)
    mids = list(r.messages(["/ccr/midpoint"]))
    assert [m.message.point.x for m in mids] == [0.3146 + i for i in range(5)]
    assert [m.log_time for m in r.raw_messages()] == sorted(t for *_, t in data)
    ranged = list(r.raw_messages("/ccr/*", start_ns=T0 + 10_000_000, end_ns=T0 + 30_000_000))
    assert [m.log_time for m in ranged] == [T0 + 10_000_000, T0 + 20_000_000]
    raw = next(r.raw_messages(["/ccr/plant_state"]))
    assert raw.data == serialize_message(data[5][2])


def test_torn_file_keeps_its_flushed_prefix(tmp_path: Path) -> None:
    path = tmp_path / "torn.mcap"
    w = BagWriter(path, flush_messages=4)
    m = PointStamped()
    for i in range(10):  # flushes after 4 and 8: two closed chunks
        m.point.x = float(i)
        w.write("/ccr/midpoint", "geometry_msgs/msg/PointStamped", serialize_message(m), T0 + i)
    size_flushed = path.stat().st_size
    w.flush()  # the last two in a third chunk
    full = path.stat().st_size
    torn = tmp_path / "cut.mcap"
    shutil.copy(path, torn)
    with open(torn, "r+b") as f:  # cut inside the third chunk, as a kill mid-write would
        f.truncate(size_flushed + (full - size_flushed) // 2)
    r = BagReader(torn)
    assert not r.complete
    assert [x.message.point.x for x in r.messages()] == [float(i) for i in range(8)]
    assert r.truncated
    s = r.summary()
    assert not s.complete and s.message_count == 8 and s.end_ns == T0 + 7
    # the untouched file, never closed: all ten, no summary
    r2 = BagReader(path)
    assert not r2.complete and sum(1 for _ in r2.raw_messages()) == 10
    w.close()
    assert BagReader(path).complete


def test_a_corrupt_chunk_is_an_error_naming_the_file(tmp_path: Path) -> None:
    path = tmp_path / "flipped.mcap"
    write_samples(path)
    data = bytearray(path.read_bytes())
    for i in range(200, 260):  # inside the first (only) chunk's compressed data
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))
    r = BagReader(path)
    assert r.complete  # the summary at the end is intact
    for kwargs in ({}, {"file_order": True}):
        with pytest.raises(BagError, match="flipped.mcap: corrupt bag"):
            list(r.raw_messages(**kwargs))


def test_bad_files_are_refused_naming_them(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="missing.mcap"):
        BagReader(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="junk.mcap is not an MCAP file"):
        BagReader(junk)
    w = BagWriter(tmp_path / "c.mcap")
    w.write("/a", "std_msgs/msg/String", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 1)
    with pytest.raises(BagError, match="already recorded as std_msgs/msg/String"):
        w.write("/a", "std_msgs/msg/Int32", b"", 2)
    w.close()
    with pytest.raises(BagError, match="closed"):
        w.add_topic("/b", "std_msgs/msg/String")
