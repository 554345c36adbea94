"""rosbag2 completeness of the bags, checked with rosbags (an independent implementation).

Our files carry what rosbag2's MCAP storage writes (QoS and type hash per channel, the
``rosbag2`` metadata record, or a bag folder with metadata.yaml), and BagReader and
ccr-analyze read a bag folder as rosbags writes one. End to end: ccr_recorder records a real
publisher (in its own process) and rosbags reads the result. A topic seen before its
publisher (only a subscriber) gets its channel when the publisher appears, with that
publisher's QoS, and keeps the messages published right away.
"""

from __future__ import annotations

import io
import json
import shutil
import signal
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from mcap.reader import make_reader
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ccr_bringup.bag_format import BagError
from ccr_bringup.bag_reader import BagReader
from ccr_bringup.bag_writer import BagWriter, open_writer
from ccr_bringup.msgdefs import find_definition_file
from ccr_bringup.run_record import load_run
from ccr_msgs.msg import ControllerState, TendonCommand

BEST_EFFORT = {"history": "keep_last", "depth": 10, "reliability": "best_effort",
               "durability": "volatile", "deadline": 0, "lifespan": 0,
               "liveliness": "automatic", "liveliness_lease_duration": 0,
               "avoid_ros_namespace_conventions": False}
LATCHED = {**BEST_EFFORT, "reliability": "reliable", "durability": "transient_local",
           "depth": 1}


def _typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in ("ccr_msgs/msg/ControllerState", "ccr_msgs/msg/TendonCommand"):
        types.update(get_types_from_msg(find_definition_file(name).read_text(), name))
    store.register(types)
    return store


#: the type hashes, as rosbags computes them from the .msg texts (rosbags' AnyReader checks
#: a bag's hashes against its own computation)
STORE = _typestore()
CMD_HASH = STORE.hash_rihs01("ccr_msgs/msg/TendonCommand")
STATE_HASH = STORE.hash_rihs01("ccr_msgs/msg/ControllerState")


def command(i: int) -> TendonCommand:
    c = TendonCommand()
    c.header.stamp.sec, c.header.stamp.nanosec = divmod(5_000_000_000 + 40_000_000 * i,
                                                        1_000_000_000)
    c.names = ["u1", "u2", "u3"]
    c.tension = [float(i), -float(i), 0.25]
    c.displacement = [1e-4 * i, 2e-4, 0.0]
    c.saturated = [i % 2 == 0, False, True]
    return c


def state(i: int) -> ControllerState:
    s = ControllerState()
    s.header.stamp = command(i).header.stamp
    s.mode = "adaptive"
    s.x.x, s.x.y, s.x.z = 0.31, 0.02, 0.33 - 1e-4 * i
    s.x_desired.x, s.x_desired.y, s.x_desired.z = 0.31, 0.02, 0.33
    s.error.z = 1e-4 * i
    s.theta_hat = [1.0 + 0.01 * i, 2.0]
    s.lyapunov = 1.0 / (i + 1)
    return s


def state_cdr(i: int) -> bytes:
    """state(i) serialized by rosbags: rclpy's serializer pads this type with 8 bytes that
    rosbags' strict decoder refuses (mcap_ros2 and rclpy read either)."""
    store = STORE
    T = store.types
    s = state(i)
    point = T["geometry_msgs/msg/Point"]
    msg = T["ccr_msgs/msg/ControllerState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=s.header.stamp.sec, nanosec=s.header.stamp.nanosec), frame_id=""),
        mode=s.mode, x=point(x=s.x.x, y=s.x.y, z=s.x.z),
        x_desired=point(x=s.x_desired.x, y=s.x_desired.y, z=s.x_desired.z),
        error=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=s.error.z), error_norm=0.0,
        s=np.zeros(0), theta_hat=np.array(s.theta_hat), tau=np.zeros(0),
        lyapunov=s.lyapunov, saturation_events=0)
    return bytes(store.serialize_cdr(msg, "ccr_msgs/msg/ControllerState"))


def record_of(path: Path) -> dict:
    """The last ``rosbag2`` metadata record's serialized metadata, parsed."""
    with open(path, "rb") as f:
        found = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    assert found, f"{path} has no rosbag2 metadata record"
    return yaml.safe_load(found[-1].metadata["serialized_metadata"])


def folder_from_record(mcap: Path, folder: Path) -> Path:
    """A bag folder of one file whose metadata.yaml is the file's rosbag2 record, as rosbag2
    reads a bare .mcap: rosbags, which needs the folder, then checks the record's content."""
    folder.mkdir()
    shutil.copy(mcap, folder / mcap.name)
    (folder / "metadata.yaml").write_text(
        yaml.safe_dump({"rosbag2_bagfile_information": record_of(mcap)}))
    return folder


def write_run(path: Path, n: int = 12) -> None:
    """A held topic (no publisher known at first) and a latched one joined by a second
    publisher later, through BagWriter."""
    with BagWriter(path) as w:
        assert w.add_topic("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                           hold=True) is None
        for i in range(n // 2):  # before the publisher is known: held, not lost
            w.write("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                    serialize_message(command(i)), 1000 * i + 1)
        assert w.held_topics() == ["/ccr/tendon_command"]
        assert w.add_topic("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand", [BEST_EFFORT],
                           CMD_HASH, hold=True) is not None
        assert w.held_topics() == []
        w.add_topic("/ccr/controller_state", "ccr_msgs/msg/ControllerState", [LATCHED], STATE_HASH)
        for i in range(n // 2, n):
            w.write("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                    serialize_message(command(i)), 1000 * i + 1)
        for i in range(n):
            w.write("/ccr/controller_state", "ccr_msgs/msg/ControllerState", state_cdr(i),
                    1000 * i + 2)
        # a second publisher, best effort: the channel and the record stay as written (rosbag2
        # and its readers match a topic's metadata with its channel)
        w.add_topic("/ccr/controller_state", "ccr_msgs/msg/ControllerState", [BEST_EFFORT])


def test_held_channel_gets_the_first_publishers_qos_and_keeps_every_message(
        tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    chans = {c.topic: c for c in summary.channels.values()}
    assert set(chans) == {"/ccr/tendon_command", "/ccr/controller_state"}
    meta = chans["/ccr/tendon_command"].metadata
    assert yaml.safe_load(meta["offered_qos_profiles"])[0]["reliability"] == "best_effort"
    assert meta["topic_type_hash"] == CMD_HASH
    counts = {chans_by_id.topic: summary.statistics.channel_message_counts[cid]
              for cid, chans_by_id in summary.channels.items()}
    assert counts == {"/ccr/tendon_command": 12, "/ccr/controller_state": 12}
    tensions = [m.message.tension[0] for m in BagReader(path).messages(["/ccr/tendon_command"])]
    assert tensions == [float(i) for i in range(12)]  # the held ones first, in order
    s = BagReader(path).summary()
    assert [q["reliability"] for q in yaml.safe_load(s.topics["/ccr/controller_state"].qos)] \
        == ["reliable"]
    assert s.topics["/ccr/tendon_command"].type_hash == CMD_HASH


def test_a_held_channel_without_publishers_is_written_at_close(tmp_path: Path) -> None:
    path = tmp_path / "held.mcap"
    with BagWriter(path, hold_limit=5) as w:
        w.add_topic("/a", "ccr_msgs/msg/TendonCommand", hold=True)
        w.add_topic("/b", "ccr_msgs/msg/TendonCommand", hold=True)
        w.write("/a", "ccr_msgs/msg/TendonCommand", serialize_message(command(0)), 1)
        for i in range(5):  # the hold limit: /b is written without QoS, nothing is lost
            w.write("/b", "ccr_msgs/msg/TendonCommand", serialize_message(command(i)), 10 + i)
        assert w.held_topics() == ["/a"]
    s = BagReader(path).summary()
    assert {t: v.count for t, v in s.topics.items()} == {"/a": 1, "/b": 5}
    assert s.topics["/a"].qos == "[]"


def test_rosbag2_record_is_rosbag2s_metadata(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path)
    with open(path, "rb") as f:  # one record, written at the close
        assert [m.name for m in make_reader(f).iter_metadata()].count("rosbag2") == 1
    meta = record_of(path)
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run.mcap"] and meta["ros_distro"]
    assert meta["message_count"] == 24
    assert meta["starting_time"] == {"nanoseconds_since_epoch": 1}
    assert meta["duration"] == {"nanoseconds": 11_002 - 1}
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    tm = topics["/ccr/controller_state"]["topic_metadata"]
    assert tm["type"] == "ccr_msgs/msg/ControllerState" and tm["serialization_format"] == "cdr"
    assert tm["type_description_hash"] == STATE_HASH
    assert [q["durability"] for q in tm["offered_qos_profiles"]] == ["transient_local"]
    assert tm["offered_qos_profiles"][0]["deadline"] == {"sec": 0, "nsec": 0}


def test_rosbags_reads_the_file_its_channels_and_its_record(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path)
    # the channels, as rosbags' MCAP storage parses them
    storage = McapReader(path)
    storage.open()
    try:
        conns = {c.topic: c for c in storage.connections}
        qos = conns["/ccr/tendon_command"].ext.offered_qos_profiles
        assert [q.reliability for q in qos] == [QosReliability.BEST_EFFORT]
        assert conns["/ccr/controller_state"].msgtype == "ccr_msgs/msg/ControllerState"
    finally:
        storage.close()
    # the record as rosbag2 uses it (metadata.yaml's content), and the messages decoded
    folder = folder_from_record(path, tmp_path / "as_folder")
    with Reader(folder) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgcount for t, c in conns.items()} == {"/ccr/tendon_command": 12,
                                                            "/ccr/controller_state": 12}
        assert conns["/ccr/controller_state"].digest == STATE_HASH
        latched = conns["/ccr/controller_state"].ext.offered_qos_profiles
        assert [q.durability for q in latched] == [QosDurability.TRANSIENT_LOCAL]
        assert latched[0].depth == 1
    # types from the bag's own schemas, their hashes checked against the record's
    with AnyReader([folder]) as reader:
        got = {}
        for conn, t, raw in reader.messages():
            got.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    cmds = [m for _, m in got["/ccr/tendon_command"]]
    assert [list(c.tension) for c in cmds] == [[float(i), -float(i), 0.25] for i in range(12)]
    assert [list(c.saturated) for c in cmds] == [[i % 2 == 0, False, True] for i in range(12)]
    states = [m for _, m in got["/ccr/controller_state"]]
    assert [s.mode for s in states] == ["adaptive"] * 12
    assert [s.theta_hat.tolist() for s in states] == [[1.0 + 0.01 * i, 2.0] for i in range(12)]
    assert [t for t, _ in got["/ccr/controller_state"]] == [1000 * i + 2 for i in range(12)]


def test_a_bag_folder_is_written_and_read_by_both(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    with open_writer(folder) as w:
        w.add_topic("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand", [BEST_EFFORT], CMD_HASH)
        for i in range(7):
            w.write("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                    serialize_message(command(i)), 100 + i)
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    with Reader(folder) as reader:
        (conn,) = reader.connections
        assert (conn.topic, conn.msgcount, conn.digest) == ("/ccr/tendon_command", 7, CMD_HASH)
        assert reader.message_count == 7 and reader.start_time == 100
    s = BagReader(folder).summary()
    assert s.path == folder and s.complete and s.topics["/ccr/tendon_command"].count == 7
    assert [m.message.tension[0] for m in BagReader(folder).messages()] == [float(i)
                                                                           for i in range(7)]
    with pytest.raises(BagError, match="exists already and is not empty"):
        open_writer(folder)


def write_rosbags_folder(folder: Path, n: int, split: bool = False) -> None:
    """A bag folder written by rosbags (rosbag2 version 9, MCAP storage): the controller's
    states and commands as ros2 bag record stores them."""
    store = _typestore()
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_cmd = w.add_connection("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                                 typestore=store)
        c_st = w.add_connection("/ccr/controller_state", "ccr_msgs/msg/ControllerState",
                                typestore=store)
        for i in range(n):
            t = 5_000_000_000 + 40_000_000 * i
            w.write(c_cmd, t, serialize_message(command(i)))
            w.write(c_st, t + 1, serialize_message(state(i)))


def test_bag_reader_and_ccr_analyze_read_a_rosbags_folder(tmp_path: Path) -> None:
    from ccr_bringup.analyze_cli import main as analyze

    folder = tmp_path / "recorded"
    write_rosbags_folder(folder, 25)
    reader = BagReader(folder)
    s = reader.summary()
    assert s.complete and s.message_count == 50
    assert s.types() == {"/ccr/tendon_command": "ccr_msgs/msg/TendonCommand",
                         "/ccr/controller_state": "ccr_msgs/msg/ControllerState"}
    st = [m.message for m in reader.messages(["/ccr/controller_state"])]
    assert [x.theta_hat[0] for x in st] == pytest.approx([1.0 + 0.01 * i for i in range(25)])
    out = io.StringIO()
    with redirect_stdout(out):
        assert analyze([str(folder), "--json"]) == 0
    row = json.loads(out.getvalue())["adaptive"]
    assert row["samples"] == 25 and row["file"] == str(folder)
    assert row["duration_s"] == pytest.approx(24 * 0.04)


def test_a_folder_of_several_files_reads_as_one_bag(tmp_path: Path) -> None:
    folder = tmp_path / "split"
    folder.mkdir()
    names = ["split_0.mcap", "split_1.mcap"]
    for part, name in enumerate(names):  # what a split recording leaves: file after file
        with BagWriter(folder / name) as w:
            for i in range(part * 5, part * 5 + 5):
                w.write("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                        serialize_message(command(i)), 100 + 2 * i)
                w.write("/ccr/controller_state", "ccr_msgs/msg/ControllerState",
                        serialize_message(state(i)), 101 + 2 * i)
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap", "relative_file_paths": names}}))
    reader = BagReader(folder)
    s = reader.summary()
    assert s.message_count == 20 and s.topics["/ccr/tendon_command"].count == 10
    assert (s.start_ns, s.end_ns) == (100, 119)
    times = [m.log_time for m in reader.raw_messages()]
    assert times == list(range(100, 120))  # log-time order across the files
    assert len(load_run(folder).t) == 10
    # a recording that never closed: no metadata.yaml, the files are read in their order
    (folder / "metadata.yaml").unlink()
    assert BagReader(folder).summary().message_count == 20


def test_bad_folders_are_refused_naming_them(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="empty: not a bag folder"):
        BagReader(empty)
    sqlite = tmp_path / "sqlite"
    sqlite.mkdir()
    (sqlite / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "sqlite3", "relative_file_paths": ["a.db3"]}}))
    with pytest.raises(BagError, match="metadata.yaml: storage_identifier 'sqlite3'"):
        BagReader(sqlite)
    missing = tmp_path / "missing"
    missing.mkdir()
    (missing / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap", "relative_file_paths": ["gone_0.mcap"]}}))
    with pytest.raises(BagError, match="lists files that are missing: .*gone_0.mcap"):
        BagReader(missing)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("just: text\n")
    with pytest.raises(BagError, match="rosbag2_bagfile_information.relative_file_paths"):
        BagReader(broken)
    with pytest.raises(BagError, match="nowhere does not exist"):
        BagReader(tmp_path / "nowhere")


# ---------------------------------------------------------------- the recorder, end to end
FAST = {"discovery_period": 0.2, "flush_period": 0.2, "diagnostics_period": 0.2}


def point(i: int) -> PointStamped:
    m = PointStamped()
    m.header.stamp.sec = i
    m.header.frame_id = "world"
    m.point.x, m.point.y, m.point.z = float(i), -0.5 * i, 1e-3 * i
    return m


def recorder_counts(peer) -> dict[str, str]:
    """count <topic> of the recorder's newest /diagnostics ({} before the first)."""
    return peer.newest_status("/ccr_recorder: ")


def _recorder_on(peer, topic: str) -> bool:
    return any(i.node_name == "ccr_recorder"
               for i in peer.node.get_subscriptions_info_by_topic(topic))


@pytest.mark.parametrize("output", ["run.mcap", "run_bag"])
def test_a_recording_reads_in_rosbags_with_qos_and_type_hashes(launch, peer, tmp_path,
                                                              output: str) -> None:
    peer.record(DiagnosticArray, "/diagnostics")
    # the controller's side first: the topic exists with a subscriber and no publisher
    peer.record(TendonCommand, "/ccr/tendon_command")
    path = tmp_path / output
    proc = launch("ccr_recorder", {"output": str(path), **FAST})
    peer.wait_for(lambda: _recorder_on(peer, "/ccr/tendon_command"), 20.0,
                  "the recorder to subscribe the publisher-less topic")
    commands = peer.node.create_publisher(
        TendonCommand, "/ccr/tendon_command",
        QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    latched = peer.node.create_publisher(
        PointStamped, "/ccr/midpoint",
        QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL))
    peer.wait_for(lambda: commands.get_subscription_count() >= 2, 20.0,
                  "the recorder and the peer on the commands")
    n = 30
    for i in range(n):  # at once: the first ones reach a channel not written yet
        commands.publish(command(i))
    peer.wait_for(lambda: _recorder_on(peer, "/ccr/midpoint"), 20.0,
                  "the recorder on the midpoint")
    peer.wait_for(lambda: latched.get_subscription_count() >= 1, 20.0, "a match")
    for i in range(5):
        latched.publish(point(i))
    want = {"count /ccr/tendon_command": str(n), "count /ccr/midpoint": "5"}
    peer.wait_for(lambda: want.items() <= recorder_counts(peer).items(), 20.0,
                  f"recorder counts {want} (last: {recorder_counts(peer)})")
    hashes = {t: str(peer.node.get_publishers_info_by_topic(t)[0].topic_type_hash)
              for t in ("/ccr/tendon_command", "/ccr/midpoint")}
    assert all(h.startswith("RIHS01_") for h in hashes.values()), hashes
    proc.send_signal_group(signal.SIGINT)
    assert proc.wait(timeout=15.0) == 0, proc.output()
    assert not [k for k in recorder_counts(peer) if k.startswith("skipped")]

    if output.endswith(".mcap"):
        mcap = path
        storage = McapReader(mcap)  # the channels as rosbags' MCAP storage parses them
        storage.open()
        try:
            qos = {c.topic: c.ext.offered_qos_profiles for c in storage.connections}
        finally:
            storage.close()
        assert [q.reliability for q in qos["/ccr/tendon_command"]] == [QosReliability.RELIABLE]
        folder = folder_from_record(mcap, tmp_path / "from_record")
    else:
        folder = path
        assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "run_bag_0.mcap"]
    (mcap_file,) = folder.glob("*.mcap")
    with open(mcap_file, "rb") as f:  # the channels' own keys, as rosbag2's storage reads them
        chans = {c.topic: c.metadata for c in make_reader(f).get_summary().channels.values()}
    assert {t: chans[t]["topic_type_hash"] for t in hashes} == hashes
    with Reader(folder) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/ccr/tendon_command"].msgtype == "ccr_msgs/msg/TendonCommand"
        assert conns["/ccr/midpoint"].msgtype == "geometry_msgs/msg/PointStamped"
        assert conns["/ccr/tendon_command"].msgcount == n  # the held ones too
        assert conns["/ccr/midpoint"].msgcount == 5
        for topic, h in hashes.items():
            assert conns[topic].digest == h
        cmd_qos = conns["/ccr/tendon_command"].ext.offered_qos_profiles
        # (DDS discovery does not carry the history depth: rosbag2 too records what it shows)
        assert [(q.reliability, q.durability) for q in cmd_qos] == [
            (QosReliability.RELIABLE, QosDurability.VOLATILE)]
        mid_qos = conns["/ccr/midpoint"].ext.offered_qos_profiles
        assert [q.durability for q in mid_qos] == [QosDurability.TRANSIENT_LOCAL]
    with AnyReader([folder]) as reader:  # decoded from the bag's schemas, hashes checked
        got: dict[str, list] = {}
        for conn, _t, raw in reader.messages():
            got.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    assert [list(c.tension) for c in got["/ccr/tendon_command"]] == [
        [float(i), -float(i), 0.25] for i in range(n)]
    assert [list(c.saturated) for c in got["/ccr/tendon_command"]] == [
        [i % 2 == 0, False, True] for i in range(n)]
    assert [p.point.x for p in got["/ccr/midpoint"]] == [float(i) for i in range(5)]
    assert {p.header.frame_id for p in got["/ccr/midpoint"]} == {"world"}
    # and our own reader, on the same file or folder
    s = BagReader(path).summary()
    assert s.topics["/ccr/tendon_command"].count == n
    assert s.topics["/ccr/midpoint"].type_hash == hashes["/ccr/midpoint"]
    assert yaml.safe_load(s.topics["/ccr/midpoint"].qos)[0]["durability"] == "transient_local"


def test_ccr_player_replays_a_rosbags_folder(launch, peer, tmp_path) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    folder = tmp_path / "points"
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/ccr/midpoint", "geometry_msgs/msg/PointStamped",
                                typestore=store)
        for i in range(8):
            w.write(conn, 1_000_000_000 + 50_000_000 * i, serialize_message(point(i)))
    peer.record(PointStamped, "/ccr/midpoint")
    proc = launch("ccr_player", {"input": str(folder), "wait_for_subscribers": 1,
                                 "wait_timeout": 20.0, "start_delay": 0.3}, ready=False)
    assert proc.wait(timeout=30.0) == 0, proc.output()
    peer.wait_for(lambda: len(peer.got("/ccr/midpoint")) >= 8, 10.0, "8 midpoints")
    assert [m.point.x for _, m in peer.got("/ccr/midpoint")] == [float(i) for i in range(8)]
