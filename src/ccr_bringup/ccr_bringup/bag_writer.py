"""Writing a bag: serialized (CDR) ROS 2 messages into an MCAP file or a rosbag2 bag folder,
in the layout of bag_format.py (no rclpy).

Chunks are compressed (zstd, else lz4, else none). ``open_writer`` writes either one file or a
rosbag2 bag folder (``metadata.yaml`` + ``<name>_0.mcap``, as ``ros2 bag record -o <name>``).

A channel record cannot change once written, so a topic whose publishers are not known yet
can be held (``add_topic(..., hold=True)``): its messages wait in memory and its channel is
written with the QoS of the first publishers given (or, at ``hold_limit`` messages or at
close, without). As in rosbag2, a topic's QoS are those known when its channel is written.

Crash safety: BagWriter closes a chunk and flushes the file at least every ``flush_period``
seconds or ``flush_messages`` messages (whichever first), so a killed process leaves a file
whose prefix (every closed chunk) bag_reader.BagReader still reads; only ``close()`` writes the
summary, the index and the ``rosbag2`` record.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from . import msgdefs
from .bag_format import (
    COMPRESSIONS,
    LIBRARY,
    MESSAGE_ENCODING,
    METADATA_FILE,
    METADATA_ROOT,
    PROFILE,
    QOS_KEY,
    ROS_DISTRO,
    ROSBAG2_RECORD,
    ROSBAG2_RECORD_KEY,
    ROSBAG2_VERSION,
    STORAGE_ID,
    TYPE_HASH_KEY,
    BagError,
    available_compression,
    qos_entry,
    qos_metadata_yaml,
)


def _compression_type(name: str) -> CompressionType:
    return {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[name]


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
