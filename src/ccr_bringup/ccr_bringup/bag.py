"""MCAP bags of ROS 2 messages: a writer of serialized (CDR) messages and a reader (no rclpy).

Files are what rosbag2's MCAP storage writes, so ROS tools and Foxglove read them: profile
``ros2``, one schema per message type (``ros2msg`` text, msgdefs.py), one channel per topic
with message encoding ``cdr`` and the publishers' QoS in the channel metadata
(``offered_qos_profiles``, YAML). Chunks are compressed (zstd, else lz4, else none).

Crash safety: BagWriter closes a chunk and flushes the file at least every ``flush_period``
seconds or ``flush_messages`` messages (whichever first), so a killed process leaves a file
whose prefix (every closed chunk) BagReader still reads; only ``close()`` writes the summary
and index. BagReader uses the summary when the file has one and otherwise streams records up
to the first torn one (``BagReader.complete`` tells which).
"""

from __future__ import annotations

import importlib.util
import os
import struct
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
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
    channel_id: int
    topic: str
    type_name: str
    count: int = 0


class BagWriter:
    """Writes serialized ROS 2 messages into an MCAP file (thread-safe).

    ``write(topic, type_name, data, log_time_ns, publish_time_ns)``: the channel and schema of
    a topic are created on its first message (or by ``add_topic`` with its QoS beforehand).
    """

    def __init__(self, path: str | os.PathLike[str], *, compression: str = "zstd",
                 chunk_size: int = 4 * 1024 * 1024, flush_period: float = 1.0,
                 flush_messages: int = 1000,
                 definitions: msgdefs.DefinitionLibrary | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression: {compression!r} is not one of {COMPRESSIONS}")
        if flush_period <= 0 or flush_messages < 1:
            raise ValueError("flush_period must be > 0 and flush_messages >= 1")
        self.path = Path(path)
        self.compression = available_compression(compression)
        self.flush_period = float(flush_period)
        self.flush_messages = int(flush_messages)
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
                  qos_profiles: Sequence[Mapping[str, Any]] = ()) -> int:
        """Register ``topic`` (one type per topic); returns its channel id."""
        with self._lock:
            return self._add_topic(topic, type_name, qos_profiles)

    def _add_topic(self, topic: str, type_name: str,
                   qos_profiles: Sequence[Mapping[str, Any]] = ()) -> int:
        self._check_open()
        ch = self._channels.get(topic)
        if ch is not None:
            if msgdefs.full_type(type_name) != ch.type_name:
                raise BagError(f"{self.path}: topic {topic} is already recorded as "
                               f"{ch.type_name}, not {type_name}")
            return ch.channel_id
        full = msgdefs.full_type(type_name)
        metadata = {"offered_qos_profiles": qos_metadata_yaml(qos_profiles)}
        cid = self._mcap.register_channel(topic, MESSAGE_ENCODING, self._schema_id(full),
                                          metadata)
        self._channels[topic] = _Channel(cid, topic, full)
        return cid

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
            cid = ch.channel_id
            self._mcap.add_message(channel_id=cid, log_time=int(log_time_ns), data=bytes(data),
                                   publish_time=int(log_time_ns if publish_time_ns is None
                                                    else publish_time_ns),
                                   sequence=int(sequence) & 0xFFFFFFFF)
            ch.count += 1
            self.message_count += 1
            self.bytes_in += len(data)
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

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path} is already closed")

    def close(self) -> None:
        """Write the last chunk, the summary and the index; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._mcap.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
    qos: str = ""


@dataclass
class BagSummary:
    path: Path
    complete: bool  # True: the file has its summary section (closed cleanly)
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


def topic_filter(topics: Iterable[str] | None) -> Callable[[str], bool]:
    if topics is None:
        return lambda _t: True
    pats = list(topics)
    return lambda t: any(fnmatchcase(t, p) for p in pats)


class BagReader:
    """Reads a bag written by BagWriter (or rosbag2's MCAP storage); complete or torn.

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

    def _read_summary(self):
        try:
            with open(self.path, "rb") as f:
                summary = SeekingReader(f).get_summary()
        except (McapError, struct.error, ValueError, OSError, EOFError):
            return None
        if summary is None or summary.statistics is None:
            return None
        return summary

    # ------------------------------------------------------------------ summary
    def summary(self) -> BagSummary:
        """Topics, types, counts and time range (from the summary section, else by a scan)."""
        s = self._read_summary()
        out = BagSummary(self.path, complete=s is not None)
        if s is not None:
            stats = s.statistics
            for cid, ch in s.channels.items():
                schema = s.schemas.get(ch.schema_id)
                out.topics[ch.topic] = TopicSummary(
                    schema.name if schema else "", stats.channel_message_counts.get(cid, 0),
                    ch.metadata.get("offered_qos_profiles", ""))
            out.message_count = stats.message_count
            out.start_ns, out.end_ns = stats.message_start_time, stats.message_end_time
            return out
        first = True
        for m in self._stream(None):
            ts = out.topics.setdefault(m.topic, TopicSummary(
                m.type_name, 0, m.channel.metadata.get("offered_qos_profiles", "")))
            ts.count += 1
            out.message_count += 1
            if first:
                out.start_ns = out.end_ns = m.log_time
                first = False
            out.start_ns = min(out.start_ns, m.log_time)
            out.end_ns = max(out.end_ns, m.log_time)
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
        decoders: dict[int, Callable[[bytes], Any]] = {}
        for m in self.raw_messages(topics, **kwargs):
            dec = decoders.get(m.channel.id)
            if dec is None:
                schema = self._schemas_seen.get(m.channel.schema_id)
                dec = self._factory.decoder_for(m.channel.message_encoding, schema)
                if dec is None:
                    raise BagError(f"{self.path}: no decoder for {m.topic} "
                                   f"({m.channel.message_encoding}, {m.type_name})")
                decoders[m.channel.id] = dec
            yield DecodedMessage(m.topic, m.type_name, dec(m.data), m.log_time, m.publish_time)

    def _raw(self, schema: Schema | None, channel: Channel, msg: Message) -> RawMessage:
        if schema is not None:
            self._schemas_seen[schema.id] = schema
        return RawMessage(channel.topic, schema.name if schema else "", msg.data, msg.log_time,
                          msg.publish_time, msg.sequence, channel)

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
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None:
                        continue
                    if want is not None and not want(ch.topic):
                        continue
                    yield self._raw(schemas.get(ch.schema_id), ch, rec)


def read_summary(path: str | os.PathLike[str]) -> BagSummary:
    return BagReader(path).summary()


def main(argv: list[str] | None = None) -> int:
    """``python -m ccr_bringup.bag FILE...``: print each bag's summary."""
    import sys
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print("usage: python -m ccr_bringup.bag FILE.mcap [...]", file=sys.stderr)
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
