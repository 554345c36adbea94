"""Reading a bag: one MCAP file (complete or torn) or a rosbag2 bag folder, as raw CDR bytes
or decoded messages, and its summary (no rclpy).

BagReader reads the files bag_writer.py writes and the folders ``ros2 bag record`` writes (one
or more .mcap files). It uses a file's summary when it has one and otherwise streams records up
to the first torn one (``BagReader.complete`` tells which): a killed recording's flushed prefix
stays readable.

    python -m ccr_bringup.bag_reader BAG [...]   # each bag's topics, types, counts, duration
"""

from __future__ import annotations

import heapq
import itertools
import os
import re
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from .bag_format import (
    MAGIC,
    METADATA_FILE,
    METADATA_ROOT,
    QOS_KEY,
    ROSBAG2_RECORD,
    ROSBAG2_RECORD_KEY,
    STORAGE_ID,
    TYPE_HASH_KEY,
    BagError,
)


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
                head = f.read(len(MAGIC))
        except OSError as exc:
            raise BagError(f"cannot read bag {self.path}: {exc.strerror or exc}") from exc
        if head != MAGIC:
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
    """``python -m ccr_bringup.bag_reader BAG...``: print each bag's summary."""
    import sys
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print("usage: python -m ccr_bringup.bag_reader BAG [...] (.mcap files or bag folders)",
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
