"""What the CCR bags hold, as rosbag2's MCAP storage (Jazzy) writes it: the names, the QoS
text, the compressions, and the error every bag module raises (no rclpy).

Profile ``ros2``, one schema per message type (``ros2msg`` text, msgdefs.py), one channel per
topic with message encoding ``cdr``, the publishers' QoS (``offered_qos_profiles``, YAML) and
the type hash (``topic_type_hash``, ``RIHS01_<hex>``) in the channel metadata, and a metadata
record ``rosbag2`` whose ``serialized_metadata`` is the bag's metadata (version 9: what
``metadata.yaml`` holds). A bag is one such file or a rosbag2 bag folder (``metadata.yaml``
and ``<name>_0.mcap``, ...). bag_writer.py writes them, bag_reader.py reads them.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping, Sequence
from typing import Any

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
LIBRARY = "ccr_bringup"
COMPRESSIONS = ("zstd", "lz4", "none")
#: the first bytes of every MCAP file
MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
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
