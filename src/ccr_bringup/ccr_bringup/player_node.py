"""``ccr_player``: replays an MCAP bag, publishing each message's recorded bytes on its topic.

Every replayed topic gets a publisher of its recorded type (reliable, so both kinds of
subscriber hear it; transient-local when all its recorded publishers were) and the raw CDR
bytes go out unchanged (header stamps included; the graph's topics in the player's namespace,
ccr_common.topics.graph_name) at the recorded timing divided by ``rate``,
from ``start_offset`` s into the bag, for the ``topics`` globs (default all). ``loop`` starts
over at the end; otherwise the node exits 0 after the last message. ``publish_clock``
publishes /clock (rosgraph_msgs/Clock) from the log times, so nodes with ``use_sim_time``
follow the replay; the recorded /clock is then not replayed. A missing or corrupt file, or a
bad parameter: an error naming it, exit 2. Parameters: config/player.yaml (replay.py).
Run: ``ccr_player BAG [--ros-args -p rate:=2.0]`` (BAG: a .mcap file or a bag folder) or
``ccr_player --ros-args --params-file src/ccr_bringup/config/player.yaml -p input:=BAG.mcap``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

import yaml
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock as ClockMsg

from ccr_common import node as ccr_node
from ccr_common import topics as ccr_topics
from ccr_common.params import ParameterError
from ccr_common.runner import EXIT_CONFIG, run_node
from ccr_common.stamps import set_ns

from .bag_format import BagError
from .replay import (
    NODE_NAME,
    SCHEMA,
    PlayerParams,
    Replayer,
    open_bag,
    replay_topics,
)
from .rosutil import import_message_type


def _all_latched(qos_text: str) -> bool:
    """True when every recorded publisher of a topic offered transient-local durability."""
    try:
        profiles = yaml.safe_load(qos_text) if qos_text else None
    except yaml.YAMLError:
        return False
    return (isinstance(profiles, list) and bool(profiles)
            and all(isinstance(p, dict) and p.get("durability") == "transient_local"
                    for p in profiles))


class PlayerNode(Node):
    def __init__(self, input_arg: str | None = None) -> None:
        super().__init__(NODE_NAME)
        self.params: PlayerParams = ccr_node.declare(
            self, SCHEMA, PlayerParams.from_mapping,
            extra={"input": input_arg} if input_arg else None)
        self.reader, self.summary = open_bag(self.params)
        self.topics = replay_topics(self.summary, self.params)
        self.pubs: dict[str, Any] = {}
        for topic, type_name in sorted(self.topics.items()):
            try:
                msg_type = import_message_type(type_name)
            except (ImportError, ValueError) as exc:
                self.get_logger().warning(f"not replaying {topic}: type {type_name!r} "
                                          f"unavailable ({exc})")
                continue
            latched = _all_latched(self.summary.topics[topic].qos)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.params.depth,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            # the graph's topics go to this player's namespace, whichever they were recorded in
            self.pubs[topic] = self.create_publisher(msg_type, ccr_topics.graph_name(topic), qos)
        self.topics = {t: self.topics[t] for t in self.pubs}
        if not self.pubs:
            raise ParameterError("topics", f"nothing to replay from {self.params.input} "
                                 f"(bag topics: {sorted(self.summary.topics)})")
        self.clock_pub = None
        if self.params.publish_clock:
            self.clock_pub = self.create_publisher(
                ClockMsg, ccr_topics.CLOCK, QoSProfile(depth=10,
                                                  reliability=ReliabilityPolicy.RELIABLE))
        self.get_logger().info(
            f"replaying {self.params.input}: {self.summary.message_count} messages, "
            f"{self.summary.duration:.3f} s, topics {sorted(self.topics)} at rate "
            f"{self.params.rate:g}" + (" with /clock" if self.clock_pub else ""))

    def _send(self, topic: str, data: bytes) -> None:
        self.pubs[topic].publish(data)

    def _send_clock(self, ns: int) -> None:
        msg = ClockMsg()
        set_ns(msg.clock, ns)
        self.clock_pub.publish(msg)

    def run(self, ok: Callable[[], bool]) -> int:
        """Play (run_node's blocking body); a bag torn past its summary: exit 2."""
        try:
            return self._play(ok)
        except BagError as exc:
            print(f"{NODE_NAME}: {exc}", file=sys.stderr)
            return EXIT_CONFIG

    def _play(self, ok: Callable[[], bool]) -> int:
        p = self.params
        if p.wait_for_subscribers > 0:
            deadline = time.monotonic() + p.wait_timeout
            while ok() and time.monotonic() < deadline and any(
                    pub.get_subscription_count() < p.wait_for_subscribers
                    for pub in self.pubs.values()):
                time.sleep(0.02)
            short = sorted(t for t, pub in self.pubs.items()
                           if pub.get_subscription_count() < p.wait_for_subscribers)
            if short:
                self.get_logger().warning(f"fewer than {p.wait_for_subscribers} subscribers "
                                          f"after {p.wait_timeout:g} s on {short}; playing")
        deadline = time.monotonic() + p.start_delay
        while ok() and time.monotonic() < deadline:
            time.sleep(0.02)
        replayer = Replayer(self.reader, self.summary, p, self.topics, self._send,
                            self._send_clock if self.clock_pub is not None else None,
                            ok=ok)
        passes = 0
        while ok():
            res = replayer.play_once()
            passes += 1
            if not ok():  # stopped by a signal
                break
            self.get_logger().info(f"pass {passes}: {res.published} messages in "
                                   f"{res.wall_s:.3f} s"
                                   + (f", {res.clock_ticks} clock ticks" if self.clock_pub
                                      else ""))
            if res.interrupted or not p.loop:
                break
        # reliable samples still unacknowledged would die with the process
        for pub in [*self.pubs.values(), *([self.clock_pub] if self.clock_pub else [])]:
            if ok():
                pub.wait_for_all_acked(Duration(seconds=1.0))
        return 0


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    rest = remove_ros_args(["ccr_player", *args])[1:]
    if len(rest) > 1:
        print(f"{NODE_NAME}: expected at most one bag file argument, got {rest}",
              file=sys.stderr)
        return EXIT_CONFIG
    return run_node(NODE_NAME, lambda: PlayerNode(rest[0] if rest else None), args,
                    config_errors=(BagError,))


if __name__ == "__main__":
    sys.exit(main())
