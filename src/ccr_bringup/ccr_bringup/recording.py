"""The ROS-free part of ccr_recorder: parameters, topic selection, subscription QoS.

QoS (docs/architecture.md): a best-effort subscriber hears both kinds of publisher, a
reliable one only reliable publishers, but reliable delivery is what makes a recording
lossless under load. So a topic is subscribed reliable while every publisher of it offers
reliable, and best effort as soon as one offers best effort (the recorder re-subscribes when
that changes);
durability is transient-local only when every publisher offers it (a late-joining recorder
then gets the latched samples), else volatile.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from ccr_common import topics as ccr_topics
from ccr_common.params import Param, ParameterError, Schema

from .bag_format import COMPRESSIONS

NODE_NAME = "ccr_recorder"
#: with take_period > 0 the subscriptions belong to the recorder's second node, named so
TAKER_SUFFIX = "_taker"

SCHEMA = Schema(NODE_NAME, [
    Param("output", "string", "",
          "bag: a .mcap file, or any other name a rosbag2 bag folder (metadata.yaml + "
          "<name>_0.mcap); '' = <bags_dir>/ccr_<UTC yyyymmdd_hhmmss>.mcap"),
    Param("bags_dir", "string", "bags",
          "folder of the automatic bag names, relative to the working directory"),
    Param("topics", "patterns", ("ccr/*", "/clock", "/diagnostics"),
          "topics to record: globs, a list or comma-separated; relative ones in the "
          "recorder's namespace"),
    Param("exclude", "patterns", (),
          "topics not to record (globs, as topics; e.g. ccr/vicon/*); '' = none"),
    Param("discovery_period", "double", 0.5, "s (wall) between looks for new topics",
          positive=True),
    Param("flush_period", "double", 1.0, "s (wall): a crash loses at most this much",
          positive=True),
    Param("flush_messages", "integer", 2000, "... or this many messages, whichever comes first",
          minimum=1),
    Param("compression", "string", "zstd", "chunk compression", choices=COMPRESSIONS),
    Param("chunk_size", "integer", 4 * 1024 * 1024,
          "bytes per chunk at most (chunks are also closed at every flush)", minimum=1024),
    # a starved recorder catches up from this history (about 5 s at 2 kHz)
    Param("depth", "integer", 10000,
          "subscription history depth per topic (the buffer while the recorder is starved)",
          minimum=1),
    Param("diagnostics_period", "double", 1.0, "s (wall) between /diagnostics",
          positive=True),
    # an executor wake-up per message costs far more than the write; at thousands of messages
    # a second (the lockstep graph) taking every queue on a timer is the cheaper way
    Param("take_period", "double", 0.0,
          "s (wall) between takes of every topic's queue by a timer; 0: one callback per "
          "message (the lockstep sim graph uses 0.01)",
          minimum=0.0),
])


@dataclass(frozen=True)
class RecorderParams:
    output: str
    bags_dir: str
    topics: tuple[str, ...]
    exclude: tuple[str, ...]
    discovery_period: float
    flush_period: float
    flush_messages: int
    compression: str
    chunk_size: int
    depth: int
    diagnostics_period: float
    take_period: float

    @classmethod
    def from_mapping(cls, given: Mapping[str, Any]) -> RecorderParams:
        v = SCHEMA.validate(given)
        if not v["topics"]:
            raise ParameterError("topics", "at least one topic pattern is needed")
        v["bags_dir"] = v["bags_dir"] or "."
        return cls(**v)

    def output_path(self, now: _dt.datetime | None = None) -> Path:
        if self.output:
            return Path(self.output).expanduser()
        now = now or _dt.datetime.now(_dt.UTC)
        return Path(self.bags_dir).expanduser() / f"ccr_{now:%Y%m%d_%H%M%S}.mcap"


def resolve_patterns(patterns: Iterable[str], namespace: str,
                     resolve_name: Callable[[str], str] | None = None) -> tuple[str, ...]:
    """Topic globs as absolute names: a relative one goes under `namespace` (`ccr/*` in /rig2:
    `/rig2/ccr/*`), so a namespaced recorder records its own graph; a glob without wildcards
    goes through `resolve_name` too (the node's, which applies its remaps: /clock remapped to
    /rig2/clock is recorded as such)."""
    out = []
    for pattern in patterns:
        if resolve_name is not None and not any(c in pattern for c in "*?["):
            out.append(resolve_name(pattern))
        else:
            out.append(ccr_topics.resolve(pattern, namespace))
    return tuple(out)


class TopicFilter:
    """Topics to record: matching one ``include`` glob and no ``exclude`` glob."""

    def __init__(self, include: Iterable[str], exclude: Iterable[str] = ()) -> None:
        self.include = tuple(include)
        self.exclude = tuple(exclude)

    def __call__(self, topic: str) -> bool:
        return (any(fnmatchcase(topic, p) for p in self.include)
                and not any(fnmatchcase(topic, p) for p in self.exclude))


@dataclass(frozen=True)
class QosChoice:
    reliable: bool
    transient_local: bool


def choose_qos(offered: Iterable[tuple[str, str]]) -> QosChoice:
    """Subscription QoS for publishers offering (reliability, durability) pairs.

    Words as ``qos_words`` gives them. No publisher known: reliable, volatile.
    """
    offered = list(offered)
    if not offered:
        return QosChoice(reliable=True, transient_local=False)
    reliable = all(r == "reliable" for r, _ in offered)
    latched = all(d == "transient_local" for _, d in offered)
    return QosChoice(reliable=reliable, transient_local=latched)


def policy_word(policy: Any) -> str:
    """``ReliabilityPolicy.BEST_EFFORT`` -> ``best_effort`` (rosbag2's spelling)."""
    name = getattr(policy, "name", str(policy))
    return str(name).lower()
