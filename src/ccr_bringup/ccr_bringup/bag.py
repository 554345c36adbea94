"""MCAP bags of ROS 2 messages: a writer of serialized (CDR) messages and a reader (no rclpy).

Files are what rosbag2's MCAP storage (Jazzy) writes, so ROS tools and Foxglove read them:
profile ``ros2``, one schema per message type (``ros2msg`` text, msgdefs.py), one channel per
topic with message encoding ``cdr``, the publishers' QoS (``offered_qos_profiles``, YAML) and
the type hash (``topic_type_hash``, ``RIHS01_<hex>``) in the channel metadata, and a metadata
record ``rosbag2`` whose ``serialized_metadata`` is the bag's metadata (version 9: what
``metadata.yaml`` holds), written when the file closes (a torn file has its channels only).
Chunks are compressed (zstd, else lz4, else none). ``open_writer`` writes either one file or
a rosbag2 bag folder (``metadata.yaml`` + ``<name>_0.mcap``); BagReader reads both, and the
folders ``ros2 bag record`` writes (one or more .mcap files).

A channel record cannot change once written, so a topic whose publishers are not known yet
can be held (``add_topic(..., hold=True)``): its messages wait in memory and its channel is
written with the QoS of the first publishers given (or, at ``hold_limit`` messages or at
close, without). As in rosbag2, a topic's QoS are those known when its channel is written.

Crash safety: BagWriter closes a chunk and flushes the file at least every ``flush_period``
seconds or ``flush_messages`` messages (whichever first), so a killed process leaves a file
whose prefix (every closed chunk) BagReader still reads; only ``close()`` writes the summary
and index. BagReader uses the summary when the file has one and otherwise streams records up
to the first torn one (``BagReader.complete`` tells which).
"""

from __future__ import annotations

import heapq
import importlib.util
import itertools
import os
import re
import struct
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory

from . import msgdefs

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
LIBRARY = "ccr_bringup"
COMPRESSIONS = ("zstd", "lz4", "none")
_MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
#: rosbag2's names: the MCAP metadata record and its key, the folder's metadata file and its
#: top-level key, the metadata version it writes in Jazzy, the storage id, the channel keys
ROSBAG2_RECORD = "rosbag2"
ROSBAG2_RECORD_KEY = "serialized_metadata"
METADATA_FILE = "metadata.yaml"
METADATA_ROOT = "rosbag2_bagfile_information"
ROSBAG2_VERSION = 9
STORAGE_ID = "mcap"
QOS_KEY = "offered_qos_profiles"
TYPE_HASH_KEY = "topic_type_hash"
#: the ROS distribution the bags are written for (rosbag2 stores it; ROS_DISTRO overrides)
ROS_DISTRO = "jazzy"


class BagError(RuntimeError):
    """A bag cannot be opened, read or written; the message names the file."""


def available_compression(preferred: str = "zstd") -> str:
    """``preferred`` if its module is installed, else the best one that is."""
    modules = {"zstd": "zstandard", "lz4": "lz4"}
    order = [preferred] + [c for c in COMPRESSIONS if c != preferred]
    for name in order:
        if name == "none" or importlib.util.find_spec(modules[name]) is not None:
            return name
    return "none"


def _compression_type(name: str) -> CompressionType:
    return {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[name]


_QOS_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
             "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")
_QOS_DURATIONS = frozenset({"deadline", "lifespan", "liveliness_lease_duration"})


def qos_entry(profile: Mapping[str, Any]) -> dict[str, Any]:
    """One publisher's QoS as rosbag2 (version 9) stores it: words, durations as {sec, nsec}."""
    out: dict[str, Any] = {}
    for key in _QOS_KEYS:
        if key in profile:
            value = profile[key]
            if key in _QOS_DURATIONS:
                sec, nsec = divmod(int(value), 1_000_000_000)
                value = {"sec": sec, "nsec": nsec}
            out[key] = value
    return out


def qos_metadata_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` text of a channel: a YAML list of the publishers' QoS.

    The layout rosbag2 reads back: policies as words (``keep_last``, ``reliable``,
    ``best_effort``, ``volatile``, ``transient_local``, ``automatic``), durations (given in ns)
    as ``{sec, nsec}`` maps, and the keys in rosbag2's order. Keys a profile lacks are left
    out. Written by hand: the keys are fixed and plain.
    """
    lines: list[str] = []
    for p in profiles:
        first = True
        for key in _QOS_KEYS:
            if key not in p:
                continue
            lead = "- " if first else "  "
            first = False
            value = p[key]
            if key in _QOS_DURATIONS:
                sec, nsec = divmod(int(value), 1_000_000_000)
                lines += [f"{lead}{key}:", f"    sec: {sec}", f"    nsec: {nsec}"]
            elif isinstance(value, bool):
                lines.append(f"{lead}{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{lead}{key}: {value}")
        if first:
            lines.append("- {}")
    return "\n".join(lines) if lines else "[]"


@dataclass
class _Channel:
    channel_id: int | None  # None while held (not written yet)
    topic: str
    type_name: str
    count: int = 0
    qos: list[dict[str, Any]] = field(default_factory=list)  # the publishers', as given
    type_hash: str = ""
    held: list[tuple[bytes, int, int, int]] | None = None


class BagWriter:
    """Writes serialized ROS 2 messages into an MCAP file (thread-safe).

    ``write(topic, type_name, data, log_time_ns, publish_time_ns)``: the channel and schema of
    a topic are created on its first message (or by ``add_topic`` with its QoS beforehand).
    With ``metadata_file`` (a bag folder's metadata.yaml) ``close()`` writes that file too.
    """

    def __init__(self, path: str | os.PathLike[str], *, compression: str = "zstd",
                 chunk_size: int = 4 * 1024 * 1024, flush_period: float = 1.0,
                 flush_messages: int = 1000,
                 definitions: msgdefs.DefinitionLibrary | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 metadata_file: str | os.PathLike[str] | None = None,
                 hold_limit: int = 10000) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression: {compression!r} is not one of {COMPRESSIONS}")
        if flush_period <= 0 or flush_messages < 1 or hold_limit < 1:
            raise ValueError("flush_period must be > 0, flush_messages and hold_limit >= 1")
        self.path = Path(path)
        self.metadata_file = None if metadata_file is None else Path(metadata_file)
        self.compression = available_compression(compression)
        self.flush_period = float(flush_period)
        self.flush_messages = int(flush_messages)
        self.hold_limit = int(hold_limit)
        self._defs = definitions or msgdefs.DefinitionLibrary()
        self._clock = clock
        self._lock = threading.Lock()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise BagError(f"cannot create bag {self.path}: {exc.strerror or exc}") from exc
        self._mcap = McapWriter(self._file, chunk_size=chunk_size,
                                compression=_compression_type(self.compression))
        self._mcap.start(profile=PROFILE, library=f"{LIBRARY} (mcap-python)")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._closed = False
        self.message_count = 0
        self.bytes_in = 0
        self.flushes = 0
        self.unflushed = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self._last_flush = self._clock()
        self._file.flush()

    # ------------------------------------------------------------------ channels
    def _schema_id(self, type_name: str) -> int:
        key = msgdefs.full_type(type_name)
        sid = self._schemas.get(key)
        if sid is None:
            text = self._defs.definition(key)
            sid = self._mcap.register_schema(key, msgdefs.SCHEMA_ENCODING, text.encode())
            self._schemas[key] = sid
        return sid

    def add_topic(self, topic: str, type_name: str,
                  qos_profiles: Sequence[Mapping[str, Any]] = (), type_hash: str = "", *,
                  hold: bool = False) -> int | None:
        """Register ``topic`` (one type per topic); returns its channel id (None: held).

        ``hold`` with no ``qos_profiles``: the channel waits for a later ``add_topic`` that
        gives them (messages meanwhile are kept). A written channel stays as it is: the
        ``rosbag2`` record repeats each channel's QoS (rosbag2 and its readers match a topic's
        metadata with its channel), so publishers that join later are not listed.
        """
        with self._lock:
            return self._add_topic(topic, type_name, qos_profiles, type_hash, hold)

    def _add_topic(self, topic: str, type_name: str,
                   qos_profiles: Sequence[Mapping[str, Any]] = (), type_hash: str = "",
                   hold: bool = False) -> int | None:
        self._check_open()
        full = msgdefs.full_type(type_name)
        ch = self._channels.get(topic)
        if ch is not None and full != ch.type_name:
            raise BagError(f"{self.path}: topic {topic} is already recorded as "
                           f"{ch.type_name}, not {type_name}")
        if ch is None:
            ch = _Channel(None, topic, full)
            self._schema_id(full)  # an unknown type fails here, before anything is kept
            self._channels[topic] = ch
        if ch.channel_id is not None:
            return ch.channel_id  # written: its record, and so its metadata, are final
        for profile in (dict(p) for p in qos_profiles):
            if profile not in ch.qos:
                ch.qos.append(profile)
        ch.type_hash = ch.type_hash or type_hash
        if qos_profiles or not hold:
            self._write_channel(ch)
        elif ch.held is None:
            ch.held = []
        return ch.channel_id

    def _write_channel(self, ch: _Channel) -> None:
        """The channel record (with the QoS known now), then the messages held for it."""
        metadata = {QOS_KEY: qos_metadata_yaml(ch.qos), TYPE_HASH_KEY: ch.type_hash}
        ch.channel_id = self._mcap.register_channel(ch.topic, MESSAGE_ENCODING,
                                                    self._schema_id(ch.type_name), metadata)
        held, ch.held = ch.held or [], None
        for data, log_time, publish_time, sequence in held:
            self._add_message(ch.channel_id, data, log_time, publish_time, sequence)

    def held_topics(self) -> list[str]:
        """Topics whose channel waits for its publishers' QoS."""
        with self._lock:
            return [t for t, c in self._channels.items() if c.channel_id is None]

    # ------------------------------------------------------------------ messages
    def write(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        with self._lock:
            ch = self._channels.get(topic)
            if ch is None:
                self._add_topic(topic, type_name)
                ch = self._channels[topic]
            elif type_name != ch.type_name and msgdefs.full_type(type_name) != ch.type_name:
                raise BagError(f"{self.path}: topic {topic} is already recorded as "
                               f"{ch.type_name}, not {type_name}")
            self._check_open()
            log_time = int(log_time_ns)
            publish_time = int(log_time if publish_time_ns is None else publish_time_ns)
            seq = int(sequence) & 0xFFFFFFFF
            ch.count += 1
            self.message_count += 1
            self.bytes_in += len(data)
            self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
            self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)
            if ch.channel_id is None:
                assert ch.held is not None
                ch.held.append((bytes(data), log_time, publish_time, seq))
                if len(ch.held) >= self.hold_limit:  # memory is bounded: write it as known
                    self._write_channel(ch)
                return
            self._add_message(ch.channel_id, data, log_time, publish_time, seq)

    def _add_message(self, cid: int, data: bytes, log_time: int, publish_time: int,
                     sequence: int) -> None:
        self._mcap.add_message(channel_id=cid, log_time=log_time, data=bytes(data),
                               publish_time=publish_time, sequence=sequence)
        self.unflushed += 1
        if self.unflushed >= self.flush_messages:
            self._flush()

    def maybe_flush(self) -> bool:
        """Flush when messages are waiting and ``flush_period`` has passed since the last one."""
        with self._lock:
            if self._closed or not self.unflushed:
                return False
            if self._clock() - self._last_flush < self.flush_period:
                return False
            self._flush()
            return True

    def flush(self) -> None:
        with self._lock:
            if not self._closed:
                self._flush()

    def _flush(self) -> None:
        self._mcap.flush()  # closes the open chunk (with its message index) and the stream
        self.flushes += 1
        self.unflushed = 0
        self._last_flush = self._clock()

    def counts(self) -> dict[str, int]:
        with self._lock:
            return {t: c.count for t, c in self._channels.items()}

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        with self._lock:
            self._check_open()
            self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # ------------------------------------------------------------------ rosbag2 metadata
    def rosbag2_metadata(self) -> dict[str, Any]:
        """The bag's metadata as rosbag2 (version 9) serializes it, this file the bag's only."""
        with self._lock:
            return self._rosbag2_metadata()

    def _rosbag2_metadata(self) -> dict[str, Any]:
        start = self.start_ns or 0
        duration = (self.end_ns or 0) - start
        topics = [{"topic_metadata": {"name": c.topic, "type": c.type_name,
                                      "serialization_format": MESSAGE_ENCODING,
                                      QOS_KEY: [qos_entry(q) for q in c.qos],
                                      "type_description_hash": c.type_hash},
                   "message_count": c.count} for c in self._channels.values()]
        return {"version": ROSBAG2_VERSION, "storage_identifier": STORAGE_ID,
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": self.message_count, "topics_with_message_count": topics,
                "compression_format": "", "compression_mode": "",
                "relative_file_paths": [self.path.name],
                "files": [{"path": self.path.name,
                           "starting_time": {"nanoseconds_since_epoch": start},
                           "duration": {"nanoseconds": duration},
                           "message_count": self.message_count}],
                "custom_data": {}, "ros_distro": os.environ.get("ROS_DISTRO") or ROS_DISTRO}

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path} is already closed")

    def close(self) -> None:
        """Write held channels, the rosbag2 record, the last chunk, the summary and the index
        (and the folder's metadata.yaml); idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                for ch in self._channels.values():
                    if ch.channel_id is None:
                        self._write_channel(ch)
                meta = self._rosbag2_metadata()
                if self.unflushed:  # the last chunk first: the record follows the messages
                    self._flush()
                self._mcap.add_metadata(ROSBAG2_RECORD,
                                        {ROSBAG2_RECORD_KEY: yaml.safe_dump(meta,
                                                                            sort_keys=False)})
                self._mcap.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()
            if self.metadata_file is not None:
                try:
                    self.metadata_file.write_text(
                        yaml.safe_dump({METADATA_ROOT: meta}, sort_keys=False))
                except OSError as exc:
                    raise BagError(f"cannot write {self.metadata_file}: "
                                   f"{exc.strerror or exc}") from exc

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_writer(output: str | os.PathLike[str], **kwargs: Any) -> BagWriter:
    """A writer of ``output``: one MCAP file when it ends in ``.mcap``, else a rosbag2 bag
    folder (created; refused when it exists and is not empty) holding ``<name>_0.mcap`` and,
    once closed, ``metadata.yaml``, as ``ros2 bag record -o <name>`` writes it."""
    out = Path(output)
    if out.suffix == ".mcap":
        return BagWriter(out, **kwargs)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BagError(f"bag folder {out} exists already and is not empty "
                       "(give a new folder, or a .mcap file)")
    return BagWriter(out / f"{out.name}_0.mcap", metadata_file=out / METADATA_FILE, **kwargs)


# ====================================================================== reading
@dataclass(frozen=True)
class RawMessage:
    topic: str
    type_name: str
    data: bytes
    log_time: int
    publish_time: int
    sequence: int
    channel: Channel
    schema: Schema | None = None


@dataclass(frozen=True)
class DecodedMessage:
    topic: str
    type_name: str
    message: Any  # a SimpleNamespace with the message's fields (mcap_ros2's decoder)
    log_time: int
    publish_time: int


@dataclass
class TopicSummary:
    type_name: str
    count: int = 0
    qos: str = ""  # the publishers' QoS, rosbag2's YAML list ("[]" or "": none known)
    type_hash: str = ""  # RIHS01_<hex>, "" when the bag has none


@dataclass
class BagSummary:
    path: Path
    complete: bool  # True: every file has its summary section (closed cleanly)
    topics: dict[str, TopicSummary] = field(default_factory=dict)
    message_count: int = 0
    start_ns: int = 0
    end_ns: int = 0

    @property
    def duration(self) -> float:
        """Seconds between the first and the last message's log time."""
        return (self.end_ns - self.start_ns) * 1e-9 if self.message_count else 0.0

    def types(self) -> dict[str, str]:
        return {t: s.type_name for t, s in self.topics.items()}

    def format(self) -> str:
        lines = [f"{self.path}: {self.message_count} messages, {len(self.topics)} topics, "
                 f"{self.duration:.3f} s" + ("" if self.complete else " (no summary: prefix)")]
        for topic, s in sorted(self.topics.items()):
            lines.append(f"  {topic}  {s.type_name}  {s.count}")
        return "\n".join(lines)

    def merge(self, other: BagSummary) -> None:
        """Add another file's summary (the next file of one bag folder)."""
        if other.message_count:
            self.start_ns = (other.start_ns if not self.message_count
                             else min(self.start_ns, other.start_ns))
            self.end_ns = max(self.end_ns, other.end_ns)
        self.message_count += other.message_count
        self.complete = self.complete and other.complete
        for topic, s in other.topics.items():
            have = self.topics.get(topic)
            if have is None:
                self.topics[topic] = TopicSummary(s.type_name, s.count, s.qos, s.type_hash)
                continue
            have.count += s.count
            have.qos = have.qos if _has_qos(have.qos) else s.qos
            have.type_hash = have.type_hash or s.type_hash


def _has_qos(text: str) -> bool:
    return bool(text) and text.strip() != "[]"


def topic_filter(topics: Iterable[str] | None) -> Callable[[str], bool]:
    """Whether a recorded topic is wanted: absolute patterns match as given, relative ones
    (the graph's names, ccr_common.topics) in any namespace (ccr/x: /ccr/x, /rig2/ccr/x)."""
    if topics is None:
        return lambda _t: True
    pats = []
    for p in topics:
        pats += [p] if p.startswith(("/", "*")) else [p, "*/" + p]
    return lambda t: any(fnmatchcase(t, p) for p in pats)


def _rosbag2_topics(serialized: str) -> dict[str, tuple[str, str]]:
    """topic -> (QoS YAML text, type hash) from a ``rosbag2`` record's metadata; {} when it
    cannot be read (an old or foreign record: the channels' own metadata is used then)."""
    try:
        meta = yaml.safe_load(serialized)
        out = {}
        for entry in meta["topics_with_message_count"]:
            tm = entry["topic_metadata"]
            qos = tm.get(QOS_KEY, [])
            # version 9 stores a list; versions < 9 a YAML text
            text = qos if isinstance(qos, str) else (yaml.safe_dump(qos, sort_keys=False)
                                                     if qos else "[]")
            out[str(tm["name"])] = (text, str(tm.get("type_description_hash", "") or ""))
        return out
    except (yaml.YAMLError, KeyError, TypeError, AttributeError):
        return {}


class McapFileReader:
    """Reads one MCAP file written by BagWriter (or rosbag2's MCAP storage); complete or torn.

    ``raw_messages`` yields the CDR bytes with their topic and type, ``messages`` decodes
    them with mcap_ros2. Both take ``topics`` (glob patterns) and a log-time range.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise BagError(f"bag file {self.path} does not exist or is not a file")
        try:
            with open(self.path, "rb") as f:
                head = f.read(len(_MAGIC))
        except OSError as exc:
            raise BagError(f"cannot read bag {self.path}: {exc.strerror or exc}") from exc
        if head != _MAGIC:
            raise BagError(f"{self.path} is not an MCAP file (bad magic)")
        self.complete = self._read_summary() is not None
        self.truncated = False  # set when a streaming read ended at a torn record
        self._factory = DecoderFactory()
        self._schemas_seen: dict[int, Schema] = {}
        self._rosbag2_text: str | None = None  # the last rosbag2 record seen while streaming

    def _read_summary(self):
        try:
            with open(self.path, "rb") as f:
                summary = SeekingReader(f).get_summary()
        except (McapError, struct.error, ValueError, OSError, EOFError):
            return None
        if summary is None or summary.statistics is None:
            return None
        return summary

    def _rosbag2_record(self) -> str | None:
        """The last ``rosbag2`` record's serialized metadata (the complete one), from the index."""
        try:
            with open(self.path, "rb") as f:
                records = [m for m in SeekingReader(f).iter_metadata()
                           if m.name == ROSBAG2_RECORD]
        except (McapError, struct.error, ValueError, OSError, EOFError):
            return None
        return records[-1].metadata.get(ROSBAG2_RECORD_KEY) if records else None

    # ------------------------------------------------------------------ summary
    def summary(self) -> BagSummary:
        """Topics, types, counts, QoS, type hashes and time range (from the summary section,
        else by a scan); the ``rosbag2`` record's QoS and hash where a channel has none."""
        s = self._read_summary()
        out = BagSummary(self.path, complete=s is not None)
        if s is not None:
            stats = s.statistics
            for cid, ch in s.channels.items():
                schema = s.schemas.get(ch.schema_id)
                out.topics[ch.topic] = TopicSummary(
                    schema.name if schema else "", stats.channel_message_counts.get(cid, 0),
                    ch.metadata.get(QOS_KEY, ""), ch.metadata.get(TYPE_HASH_KEY, ""))
            out.message_count = stats.message_count
            out.start_ns, out.end_ns = stats.message_start_time, stats.message_end_time
            record = self._rosbag2_record()
        else:
            first = True
            for m in self._stream(None):
                ts = out.topics.setdefault(m.topic, TopicSummary(
                    m.type_name, 0, m.channel.metadata.get(QOS_KEY, ""),
                    m.channel.metadata.get(TYPE_HASH_KEY, "")))
                ts.count += 1
                out.message_count += 1
                if first:
                    out.start_ns = out.end_ns = m.log_time
                    first = False
                out.start_ns = min(out.start_ns, m.log_time)
                out.end_ns = max(out.end_ns, m.log_time)
            record = self._rosbag2_text
        for topic, (qos, type_hash) in _rosbag2_topics(record or "").items():
            ts = out.topics.get(topic)
            if ts is not None:
                ts.qos = ts.qos if _has_qos(ts.qos) else qos
                ts.type_hash = ts.type_hash or type_hash
        return out

    # ------------------------------------------------------------------ messages
    def raw_messages(self, topics: Iterable[str] | None = None, *, start_ns: int | None = None,
                     end_ns: int | None = None, file_order: bool = False
                     ) -> Iterator[RawMessage]:
        """Messages in log-time order (file order with ``file_order`` or on a torn file).

        ``start_ns`` is inclusive, ``end_ns`` exclusive.
        """
        want = topic_filter(topics)
        if not self.complete or file_order:
            for m in self._stream(want):
                if start_ns is not None and m.log_time < start_ns:
                    continue
                if end_ns is not None and m.log_time >= end_ns:
                    continue
                yield m
            return
        try:
            with open(self.path, "rb") as f:
                reader = SeekingReader(f, validate_crcs=True)
                summary = reader.get_summary()
                chosen = [c.topic for c in summary.channels.values() if want(c.topic)]
                if not chosen:
                    return
                for schema, channel, msg in reader.iter_messages(
                        topics=chosen, starting_at=start_ns, ending_before=end_ns,
                        log_time_order=True):
                    yield self._raw(schema, channel, msg)
        except Exception as exc:  # noqa: BLE001 - mcap, struct, zstd/lz4 errors of a bad chunk
            raise BagError(f"{self.path}: corrupt bag ({type(exc).__name__}: {exc})") from exc

    def messages(self, topics: Iterable[str] | None = None, **kwargs: Any
                 ) -> Iterator[DecodedMessage]:
        """Decoded messages (``SimpleNamespace`` objects with the message's fields)."""
        return _decode(self.path, self._factory, self.raw_messages(topics, **kwargs))

    def _raw(self, schema: Schema | None, channel: Channel, msg: Message) -> RawMessage:
        if schema is not None:
            self._schemas_seen[schema.id] = schema
        return RawMessage(channel.topic, schema.name if schema else "", msg.data, msg.log_time,
                          msg.publish_time, msg.sequence, channel, schema)

    def _stream(self, want: Callable[[str], bool] | None) -> Iterator[RawMessage]:
        """Every message record in file order, up to the end or the first torn record."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        self.truncated = False
        with open(self.path, "rb") as f:
            records = StreamReader(f, validate_crcs=True).records
            while True:
                try:
                    rec = next(records)
                except StopIteration:
                    return
                except Exception as exc:  # noqa: BLE001 - torn records raise many kinds
                    # a killed recording ends in a torn chunk or record (short read, bad
                    # length, a decompressor error): what came before it is the readable prefix
                    if self.complete:
                        raise BagError(f"{self.path}: corrupt bag "
                                       f"({type(exc).__name__}: {exc})") from exc
                    self.truncated = True
                    return
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                    self._schemas_seen[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Metadata) and rec.name == ROSBAG2_RECORD:
                    self._rosbag2_text = rec.metadata.get(ROSBAG2_RECORD_KEY)
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None:
                        continue
                    if want is not None and not want(ch.topic):
                        continue
                    yield self._raw(schemas.get(ch.schema_id), ch, rec)


def _decode(path: Path, factory: DecoderFactory, raws: Iterable[RawMessage]
            ) -> Iterator[DecodedMessage]:
    decoders: dict[tuple[int, int], Callable[[bytes], Any]] = {}
    keep: list[Schema | None] = []  # the schemas keyed by id() stay alive
    for m in raws:
        key = (id(m.schema), m.channel.id)
        dec = decoders.get(key)
        if dec is None:
            dec = factory.decoder_for(m.channel.message_encoding, m.schema)
            if dec is None:
                raise BagError(f"{path}: no decoder for {m.topic} "
                               f"({m.channel.message_encoding}, {m.type_name})")
            decoders[key] = dec
            keep.append(m.schema)
        yield DecodedMessage(m.topic, m.type_name, dec(m.data), m.log_time, m.publish_time)


def _file_index(path: Path) -> tuple[int, str]:
    """Sort key of a folder's .mcap files: rosbag2 numbers them <name>_0, <name>_1, ..."""
    found = re.search(r"_(\d+)$", path.stem)
    return (int(found.group(1)) if found else -1, path.name)


def bag_files(folder: Path) -> list[Path]:
    """The .mcap files of a rosbag2 bag folder, in order: those metadata.yaml lists, else
    (a recording that never closed) every .mcap in it. BagError naming what is wrong."""
    meta_path = folder / METADATA_FILE
    if not meta_path.is_file():
        files = sorted(folder.glob("*.mcap"), key=_file_index)
        if not files:
            raise BagError(f"{folder}: not a bag folder (no {METADATA_FILE}, no .mcap file)")
        return files
    try:
        meta = yaml.safe_load(meta_path.read_text())
        info = meta[METADATA_ROOT]
        storage = info.get("storage_identifier", "")
        names = info["relative_file_paths"]
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f"{meta_path}: cannot be read ({exc})") from exc
    except (KeyError, TypeError, AttributeError) as exc:
        raise BagError(f"{meta_path}: expected {METADATA_ROOT}.relative_file_paths "
                       f"(rosbag2's layout), missing {exc}") from exc
    if storage != STORAGE_ID:
        raise BagError(f"{meta_path}: storage_identifier {storage!r}: only {STORAGE_ID!r} "
                       "bags can be read (convert with `ros2 bag convert`)")
    if not isinstance(names, list) or not names:
        raise BagError(f"{meta_path}: relative_file_paths: expected a list of files")
    # rosbag2 has written these relative to the folder and, in old versions, with it
    files = [folder / Path(str(n)).name for n in names]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise BagError(f"{meta_path}: lists files that are missing: {', '.join(missing)}")
    return files


class BagReader:
    """Reads a bag: one MCAP file, or a rosbag2 bag folder (metadata.yaml and its .mcap
    files, or only .mcap files after a recording that never closed).

    ``raw_messages`` yields the CDR bytes with their topic and type, ``messages`` decodes
    them with mcap_ros2. Both take ``topics`` (glob patterns) and a log-time range. A folder
    of several files is read as one bag: in log-time order across them, or file after file
    with ``file_order`` (or when one of them is torn).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            self.files = [McapFileReader(p) for p in bag_files(self.path)]
        elif self.path.is_file():
            self.files = [McapFileReader(self.path)]
        else:
            raise BagError(f"bag {self.path} does not exist (expected a .mcap file or a "
                           "bag folder)")
        self.complete = all(f.complete for f in self.files)
        self._factory = DecoderFactory()

    @property
    def truncated(self) -> bool:
        """True when a streaming read ended at a torn record."""
        return any(f.truncated for f in self.files)

    def summary(self) -> BagSummary:
        """Topics, types, counts, QoS, type hashes and time range of every file."""
        out = BagSummary(self.path, complete=True)
        for f in self.files:
            out.merge(f.summary())
        return out

    def raw_messages(self, topics: Iterable[str] | None = None, *, start_ns: int | None = None,
                     end_ns: int | None = None, file_order: bool = False
                     ) -> Iterator[RawMessage]:
        """Messages in log-time order (file order with ``file_order`` or on a torn file).

        ``start_ns`` is inclusive, ``end_ns`` exclusive.
        """
        streams = [f.raw_messages(topics, start_ns=start_ns, end_ns=end_ns,
                                  file_order=file_order) for f in self.files]
        if len(streams) == 1:
            return streams[0]
        if file_order or not self.complete:
            return itertools.chain.from_iterable(streams)
        return heapq.merge(*streams, key=lambda m: m.log_time)

    def messages(self, topics: Iterable[str] | None = None, **kwargs: Any
                 ) -> Iterator[DecodedMessage]:
        """Decoded messages (``SimpleNamespace`` objects with the message's fields)."""
        return _decode(self.path, self._factory, self.raw_messages(topics, **kwargs))


def read_summary(path: str | os.PathLike[str]) -> BagSummary:
    return BagReader(path).summary()


def main(argv: list[str] | None = None) -> int:
    """``python -m ccr_bringup.bag BAG...``: print each bag's summary."""
    import sys
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print("usage: python -m ccr_bringup.bag BAG [...] (.mcap files or bag folders)",
              file=sys.stderr)
        return 2
    rc = 0
    for name in args:
        try:
            print(read_summary(name).format())
        except BagError as exc:
            print(f"error: {exc}", file=sys.stderr)
            rc = 2
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
