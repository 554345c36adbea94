"""The ROS-free part of ccr_player: parameters and the replay schedule.

A bag's messages are replayed at ``t_wall = t0 + (log_time - first) / rate``, where ``first``
is the bag's first log time plus ``start_offset``. With ``publish_clock`` a clock value
follows the same line: one tick with a message's own log time just before that message goes
out, and ticks every ``clock_period`` s of wall time in between (so sim-time nodes see time
move during gaps), never going backwards within one pass.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccr_common import topics as ccr_topics
from ccr_common.params import Param, ParameterError, Schema

from .bag_format import BagError
from .bag_reader import BagReader, BagSummary, RawMessage, topic_filter

NODE_NAME = "ccr_player"

SCHEMA = Schema(NODE_NAME, [
    Param("input", "string", "",
          "the bag (a .mcap file or a bag folder); or give it as the first argument"),
    Param("rate", "double", 1.0, "playback speed factor: 2.0 plays twice as fast",
          positive=True),
    Param("start_offset", "double", 0.0, "s of bag time skipped from the first message",
          minimum=0.0),
    Param("topics", "patterns", (),
          "globs, a list or comma-separated; relative ones (ccr/*) match the graph's topics "
          "of any recorded namespace; '' = every topic"),
    Param("loop", "bool", False, "start over at the end (else exit 0 after the last message)"),
    Param("publish_clock", "bool", False,
          "publish /clock from the log times (the recorded /clock is skipped)"),
    Param("clock_period", "double", 0.01, "s (wall) between /clock ticks between messages",
          positive=True),
    Param("wait_for_subscribers", "integer", 0,
          "> 0: first wait for this many subscribers on every topic", minimum=0),
    Param("wait_timeout", "double", 10.0,
          "s (wall) that wait takes at most (then it plays anyway, with a warning)",
          minimum=0.0),
    Param("start_delay", "double", 1.0,
          "s (wall) after creating the publishers (discovery), before playing", minimum=0.0),
    Param("depth", "integer", 100, "publisher history depth", minimum=1),
])


@dataclass(frozen=True)
class PlayerParams:
    input: str
    rate: float
    start_offset: float
    topics: tuple[str, ...]
    loop: bool
    publish_clock: bool
    clock_period: float
    wait_for_subscribers: int
    wait_timeout: float
    start_delay: float
    depth: int

    @classmethod
    def from_mapping(cls, given: Mapping[str, Any]) -> PlayerParams:
        v = SCHEMA.validate(given)
        if not v["input"]:
            raise ParameterError("input", "no bag file given "
                                 "(-p input:=FILE.mcap or the file as argument)")
        return cls(**v)


def open_bag(params: PlayerParams) -> tuple[BagReader, BagSummary]:
    """Open and summarize the input; BagError naming the file when it is missing or corrupt."""
    path = Path(params.input).expanduser()
    reader = BagReader(path)
    summary = reader.summary()
    if summary.message_count == 0:
        why = ("corrupt or torn: no readable message after its header" if reader.truncated
               else "the bag holds no messages")
        raise BagError(f"{path}: {why}")
    return reader, summary


def replay_topics(summary: BagSummary, params: PlayerParams) -> dict[str, str]:
    """topic -> type of what is replayed (the recorded /clock, in whatever namespace it was
    recorded, is left out with publish_clock)."""
    chosen = {}
    absolute = topic_filter([p for p in params.topics if p.startswith("/")])
    # a relative pattern (ccr/*) selects the graph's topics in whatever namespace they were
    relative = topic_filter([p for p in params.topics if not p.startswith("/")])
    for topic, s in summary.topics.items():
        if params.topics and not (absolute(topic) or relative(ccr_topics.graph_name(topic))):
            continue
        if params.publish_clock and ccr_topics.graph_name(topic) == ccr_topics.CLOCK:
            continue
        chosen[topic] = s.type_name
    return chosen


@dataclass
class PassResult:
    published: int = 0
    clock_ticks: int = 0
    wall_s: float = 0.0
    interrupted: bool = False


class Replayer:
    """Plays one pass of a bag through callbacks (publish, clock) on a wall clock.

    ``publish(topic, data)``, ``clock(ns)`` (or None), ``ok()`` says whether to go on;
    ``now``/``sleep`` are injectable so the schedule is testable without ROS.
    """

    def __init__(self, reader: BagReader, summary: BagSummary, params: PlayerParams,
                 topics: Mapping[str, str], publish: Callable[[str, bytes], None],
                 clock: Callable[[int], None] | None = None,
                 ok: Callable[[], bool] = lambda: True,
                 now: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.reader = reader
        self.summary = summary
        self.params = params
        self.topics = dict(topics)
        self.publish = publish
        self.clock = clock
        self.ok = ok
        self.now = now
        self.sleep = sleep
        self.first_ns = summary.start_ns + round(params.start_offset * 1e9)

    def _messages(self) -> Iterator[RawMessage]:
        if not self.topics:
            return iter(())
        return self.reader.raw_messages(list(self.topics), start_ns=self.first_ns)

    def play_once(self) -> PassResult:
        res = PassResult()
        rate = self.params.rate
        t0 = self.now()
        last_clock = -1

        def tick(ns: int) -> None:
            nonlocal last_clock
            if self.clock is not None and ns > last_clock:
                self.clock(ns)
                last_clock = ns
                res.clock_ticks += 1

        for m in self._messages():
            target = t0 + (m.log_time - self.first_ns) * 1e-9 / rate
            while True:
                if not self.ok():
                    res.interrupted = True
                    res.wall_s = self.now() - t0
                    return res
                left = target - self.now()
                if left <= 0:
                    break
                if self.clock is not None:
                    step = min(left, self.params.clock_period)
                    self.sleep(step)
                    elapsed = self.now() - t0
                    tick(min(m.log_time, self.first_ns + round(elapsed * rate * 1e9)))
                else:
                    self.sleep(min(left, 0.05))
            tick(m.log_time)
            self.publish(m.topic, m.data)
            res.published += 1
        res.wall_s = self.now() - t0
        return res
