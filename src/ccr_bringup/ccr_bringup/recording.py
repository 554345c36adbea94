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
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from . import bag
from .params import (
    ParameterError,
    as_float,
    as_int,
    as_patterns,
    as_str,
    check_known,
)

NODE_NAME = "ccr_recorder"

DEFAULTS: dict[str, Any] = {
    "output": "",                 # "" = <bags_dir>/ccr_<UTC date>_<time>.mcap
    "bags_dir": "bags",
    "topics": ["/ccr/*", "/clock", "/diagnostics"],
    "exclude": "",
    "discovery_period": 0.5,      # s (wall) between looks for new topics
    "flush_period": 1.0,          # s (wall): a crash loses at most this much
    "flush_messages": 2000,       # ... or this many messages
    "compression": "zstd",
    "chunk_size": 4 * 1024 * 1024,
    "depth": 10000,               # subscription history depth per topic (a starved recorder
                                  # catches up from it; ~5 s at 2 kHz)
    "diagnostics_period": 1.0,    # s (wall)
}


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

    @classmethod
    def from_mapping(cls, given: Mapping[str, Any]) -> RecorderParams:
        check_known(NODE_NAME, given, DEFAULTS)
        v = {**DEFAULTS, **{k: given[k] for k in given if k in DEFAULTS}}
        compression = as_str("compression", v["compression"])
        if compression not in bag.COMPRESSIONS:
            raise ParameterError(f"parameter compression: {compression!r} is not one of "
                                 f"{list(bag.COMPRESSIONS)}")
        topics = as_patterns("topics", v["topics"])
        if not topics:
            raise ParameterError("parameter topics: at least one topic pattern is needed")
        return cls(
            output=as_str("output", v["output"]),
            bags_dir=as_str("bags_dir", v["bags_dir"]) or ".",
            topics=topics,
            exclude=as_patterns("exclude", v["exclude"]),
            discovery_period=as_float("discovery_period", v["discovery_period"], minimum=0.0,
                                      exclusive=True),
            flush_period=as_float("flush_period", v["flush_period"], minimum=0.0,
                                  exclusive=True),
            flush_messages=as_int("flush_messages", v["flush_messages"], minimum=1),
            compression=compression,
            chunk_size=as_int("chunk_size", v["chunk_size"], minimum=1024),
            depth=as_int("depth", v["depth"], minimum=1),
            diagnostics_period=as_float("diagnostics_period", v["diagnostics_period"],
                                        minimum=0.0, exclusive=True),
        )

    def output_path(self, now: _dt.datetime | None = None) -> Path:
        if self.output:
            return Path(self.output).expanduser()
        now = now or _dt.datetime.now(_dt.UTC)
        return Path(self.bags_dir).expanduser() / f"ccr_{now:%Y%m%d_%H%M%S}.mcap"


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
