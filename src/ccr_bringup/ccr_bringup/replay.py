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

from . import bag
from .params import (
    ParameterError,
    as_bool,
    as_float,
    as_int,
    as_patterns,
    as_str,
    check_known,
)

NODE_NAME = "ccr_player"
CLOCK_TOPIC = "/clock"

DEFAULTS: dict[str, Any] = {
    "input": "",
    "rate": 1.0,
    "start_offset": 0.0,   # s of bag time skipped at the start
    "topics": "",          # "" = every topic of the bag
    "loop": False,
    "publish_clock": False,
    "clock_period": 0.01,  # s (wall) between /clock ticks with publish_clock
    "wait_for_subscribers": 0,  # > 0: first wait until every topic has this many subscribers
    "wait_timeout": 10.0,  # s (wall) that wait may take at most (then play anyway, warn)
    "start_delay": 1.0,    # s (wall) after creating the publishers (discovery) before playing
    "depth": 100,          # publisher history depth
}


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
        check_known(NODE_NAME, given, DEFAULTS)
        v = {**DEFAULTS, **{k: given[k] for k in given if k in DEFAULTS}}
        path = as_str("input", v["input"])
        if not path:
            raise ParameterError("parameter input: no bag file given "
                                 "(-p input:=FILE.mcap or the file as argument)")
        return cls(
            input=path,
            rate=as_float("rate", v["rate"], minimum=0.0, exclusive=True),
            start_offset=as_float("start_offset", v["start_offset"], minimum=0.0),
            topics=as_patterns("topics", v["topics"]),
            loop=as_bool("loop", v["loop"]),
            publish_clock=as_bool("publish_clock", v["publish_clock"]),
            clock_period=as_float("clock_period", v["clock_period"], minimum=0.0,
                                  exclusive=True),
            wait_for_subscribers=as_int("wait_for_subscribers", v["wait_for_subscribers"],
                                        minimum=0),
            wait_timeout=as_float("wait_timeout", v["wait_timeout"], minimum=0.0),
            start_delay=as_float("start_delay", v["start_delay"], minimum=0.0),
            depth=as_int("depth", v["depth"], minimum=1),
        )


def open_bag(params: PlayerParams) -> tuple[bag.BagReader, bag.BagSummary]:
    """Open and summarize the input; BagError naming the file when it is missing or corrupt."""
    path = Path(params.input).expanduser()
    reader = bag.BagReader(path)
    summary = reader.summary()
    if summary.message_count == 0:
        why = ("corrupt or torn: no readable message after its header" if reader.truncated
               else "the bag holds no messages")
        raise bag.BagError(f"{path}: {why}")
    return reader, summary


def replay_topics(summary: bag.BagSummary, params: PlayerParams) -> dict[str, str]:
    """topic -> type of what is replayed (the recorded /clock is left out with publish_clock)."""
    chosen = {}
    for topic, s in summary.topics.items():
        if params.topics and not bag.topic_filter(params.topics)(topic):
            continue
        if params.publish_clock and topic == CLOCK_TOPIC:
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

    def __init__(self, reader: bag.BagReader, summary: bag.BagSummary, params: PlayerParams,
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

    def _messages(self) -> Iterator[bag.RawMessage]:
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
