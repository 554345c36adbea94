"""``ccr_recorder``: records ROS 2 topics raw (serialized CDR) into an MCAP bag.

Subscribes, with ``raw=True`` (the bytes are never deserialized), every topic whose name
matches a ``topics`` glob and no ``exclude`` glob (default: ccr/* of its namespace, /clock,
/diagnostics); it looks for new topics every ``discovery_period`` s, so nodes started later
are recorded too. QoS per topic: reliable while all publishers are reliable, else best effort
(recording.py says why). A topic seen before any publisher of it (only subscribers) is held:
its channel is written, with the publishers' QoS, when the first publisher is known (at its
first message, or at the next discovery), and its messages wait until then (as in rosbag2,
a channel's QoS are those of the publishers known when it is written). Each channel carries
the topic's type hash (``topic_type_hash``); the file ends with rosbag2's metadata record.
Each message's log time is its receive time on the node's clock (ROS time: sim time with
``use_sim_time``, at the take; else system time, DDS's reception timestamp); its publish time
is the DDS source timestamp.
With ``take_period`` > 0 the subscriptions belong to a second node that no executor waits on,
and a timer takes every topic's queue each ``take_period`` s instead of the executor waking
once per message (in rclpy each wake-up costs far more than writing the message: in the
lockstep graph, thousands of messages a second, the recorder needed the most CPU of all the
processes). Publisher matches are then seen at the takes.
Parameters: config/recorder.yaml (recording.py validates them).

Shutdown: SIGINT or SIGTERM stops taking new work, drains what DDS already delivered, and
closes the file (summary and index written), exit 0. The file is flushed (chunk closed) at
least every ``flush_period`` s or ``flush_messages`` messages, so after a crash or SIGKILL the
prefix up to the last flush stays readable. /diagnostics every ``diagnostics_period`` s, and at
once when a subscription matches or loses a publisher: the output, the topics, the message
counts and per topic the publishers its subscription has matched (``publishers <topic>``;
ccr-experiment starts a run once the ones it needs are there: seeing a subscription in the ROS
graph does not mean it has matched a publisher yet).
``output`` ending in ``.mcap`` is one file, anything else a rosbag2 bag folder (metadata.yaml
and ``<name>_0.mcap``). Run: ``ccr_recorder --ros-args --params-file
src/ccr_bringup/config/recorder.yaml [-p output:=run.mcap]``.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ccr_common import node as ccr_node
from ccr_common import topics as ccr_topics
from ccr_common.diagnostics import kv
from ccr_common.runner import run_node

from . import msgdefs
from .bag_format import BagError
from .bag_writer import open_writer
from .recording import (
    NODE_NAME,
    SCHEMA,
    TAKER_SUFFIX,
    QosChoice,
    RecorderParams,
    TopicFilter,
    choose_qos,
    policy_word,
    resolve_patterns,
)
from .rosutil import import_message_type, take_serialized

_DRAIN_S = 0.3  # s spent taking what DDS already delivered, after a stop signal
_BATCH = 500  # messages taken per callback at most (timers must still get their turn)


class _Recorded:
    def __init__(self, type_name: str, choice: QosChoice, sub: Any, held: list[bool]) -> None:
        self.type_name = type_name
        self.choice = choice
        self.sub = sub
        self.held = held  # [True] while the bag holds the channel (shared with the callback)


def type_hash_text(infos: list[Any]) -> str:
    """The topic's type hash as rosbag2 stores it (``RIHS01_<hex>``), from the first endpoint
    that reports a valid one; "" when none does."""
    for info in infos:
        text = str(getattr(info, "topic_type_hash", ""))
        if text.startswith("RIHS"):
            return text
    return ""


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.params: RecorderParams = ccr_node.declare(self, SCHEMA, RecorderParams.from_mapping)
        p = self.params
        def patterns(given: tuple[str, ...]) -> tuple[str, ...]:
            return resolve_patterns(given, self.get_namespace(), self.resolve_topic_name)
        self.filter = TopicFilter(patterns(p.topics), patterns(p.exclude))
        self.path = p.output_path()
        self.writer = open_writer(self.path, compression=p.compression,
                                  chunk_size=p.chunk_size, flush_period=p.flush_period,
                                  flush_messages=p.flush_messages)
        self.writer.metadata("ccr_recorder", {
            "topics": ",".join(self.filter.include), "exclude": ",".join(self.filter.exclude),
            "namespace": self.get_namespace(),
            "log_time": "ros_time" if self._sim_time() else "system_time",
            "started_unix_ns": time.time_ns()})
        self.recorded: dict[str, _Recorded] = {}
        self.skipped: dict[str, str] = {}  # topic -> why it is not recorded
        self.errors = 0
        self.stopping = False
        self._matched: dict[str, int] = {}
        # take mode: the subscriptions on a node nobody spins (own name, so a __node remap of
        # the recorder cannot give two nodes one name)
        self._taker: Node | None = None
        if p.take_period > 0.0:
            self._taker = Node(self.get_name() + TAKER_SUFFIX, namespace=self.get_namespace(),
                               context=self.context, use_global_arguments=False,
                               start_parameter_services=False)
        self._diag_pub = self.create_publisher(
            DiagnosticArray, ccr_topics.DIAGNOSTICS,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p.discovery_period, self.discover, clock=steady)
        self.create_timer(min(p.flush_period / 2.0, 0.25), self._on_flush_timer, clock=steady)
        self.create_timer(p.diagnostics_period, self.publish_diagnostics, clock=steady)
        if self._taker is not None:
            self.create_timer(p.take_period, self.take_all, clock=steady)
        self.discover()
        self.get_logger().info(
            f"recording to {self.path} (compression {self.writer.compression}): "
            f"topics {list(self.filter.include)} exclude {list(self.filter.exclude)}")

    def _sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    # ------------------------------------------------------------------ discovery
    def discover(self) -> None:
        if self.stopping:
            return
        for topic, types in self.get_topic_names_and_types():
            if not self.filter(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f"{len(types)} types on the topic: {types}")
                continue
            type_name = types[0]
            infos = self.get_publishers_info_by_topic(topic)
            offered = [(policy_word(i.qos_profile.reliability),
                        policy_word(i.qos_profile.durability)) for i in infos]
            choice = choose_qos(offered)
            have = self.recorded.get(topic)
            if have is not None:
                if have.type_name != type_name:
                    self._skip(topic, f"type changed from {have.type_name} to {type_name}")
                    continue
                if infos and have.held[0]:
                    self._offered(topic, type_name, infos, have.held)
                if have.choice == choice or not infos:
                    continue
                # a publisher with other QoS appeared: subscribe again in a way that hears it,
                # after writing what the old subscription has queued already
                try:
                    have.sub.callback.drain(10 * self.params.depth)
                except (BagError, OSError):
                    self.errors += 1
                (self._taker or self).destroy_subscription(have.sub)
                self.get_logger().info(f"{topic}: publishers changed QoS, re-subscribing "
                                       f"{'reliable' if choice.reliable else 'best effort'}")
            held = have.held if have is not None else [False]
            try:
                msg_type = import_message_type(type_name)
                if have is None:
                    self._offered(topic, type_name, infos, held)
            except (ImportError, AttributeError, ValueError, msgdefs.DefinitionNotFoundError,
                    BagError) as exc:
                self._skip(topic, str(exc))
                continue
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=self.params.depth,
                reliability=(ReliabilityPolicy.RELIABLE if choice.reliable
                             else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if choice.transient_local
                            else DurabilityPolicy.VOLATILE))
            holder: list[Any] = []
            callback = self._callback(topic, type_name, msg_type, holder, held)
            if self._taker is not None:
                sub = self._taker.create_subscription(msg_type, topic, callback, qos, raw=True)
            else:
                sub = self.create_subscription(
                    msg_type, topic, callback, qos, raw=True,
                    event_callbacks=SubscriptionEventCallbacks(matched=self._on_matched))
            holder.append(sub)
            self.recorded[topic] = _Recorded(type_name, choice, sub, held)
            self.skipped.pop(topic, None)
            if have is None:
                self.get_logger().info(
                    f"recording {topic} ({type_name}, "
                    f"{'reliable' if choice.reliable else 'best effort'})")

    def _offered(self, topic: str, type_name: str, infos: list[Any], held: list[bool]) -> None:
        """Tell the bag the publishers' QoS and the type hash: a held channel is written once a
        publisher is known."""
        type_hash = type_hash_text(infos) or type_hash_text(
            self.get_subscriptions_info_by_topic(topic))
        cid = self.writer.add_topic(topic, type_name,
                                    [self._qos_dict(i.qos_profile) for i in infos], type_hash,
                                    hold=True)
        held[0] = cid is None

    def _skip(self, topic: str, why: str) -> None:
        if self.skipped.get(topic) != why:
            self.skipped[topic] = why
            self.get_logger().warning(f"not recording {topic}: {why}")

    @staticmethod
    def _qos_dict(q: Any) -> dict[str, Any]:
        return {"history": policy_word(q.history), "depth": q.depth,
                "reliability": policy_word(q.reliability),
                "durability": policy_word(q.durability),
                "deadline": q.deadline.nanoseconds, "lifespan": q.lifespan.nanoseconds,
                "liveliness": policy_word(q.liveliness),
                "liveliness_lease_duration": q.liveliness_lease_duration.nanoseconds,
                "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}

    def _callback(self, topic: str, type_name: str, msg_type: Any, holder: list[Any],
                  held: list[bool]):
        writer = self.writer
        clock = self.get_clock()
        sim_time = self._sim_time()
        # Receive time: the ROS clock with use_sim_time (sim time), else the system clock read
        # directly (the same value as the ROS clock then, at a fraction of its cost).
        now_ns = (lambda: clock.now().nanoseconds) if sim_time else time.time_ns

        def write(data: bytes, info: dict[str, Any], log_time: int | None = None) -> None:
            log_time = now_ns() if log_time is None else log_time
            if held[0]:  # a message means a publisher: its QoS are known now, usually
                infos = self.get_publishers_info_by_topic(topic)
                if infos:
                    self._offered(topic, type_name, infos, held)
            writer.write(topic, type_name, data, log_time,
                         int(info.get("source_timestamp", log_time)),
                         int(info.get("publication_sequence_number", 0) or 0))

        def take(limit: int) -> list[tuple[bytes, dict[str, Any]]]:
            """Up to ``limit`` messages already queued on this topic, with their infos."""
            return take_serialized(holder[0], msg_type, limit) if holder else []

        def drain(limit: int) -> None:
            """Take (and write) up to ``limit`` messages already queued on this topic."""
            for data, info in take(limit):
                write(data, info)

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            try:
                write(data, info)
                # The executor takes one message per wake-up and its wake-ups cost far more
                # than writing; under load, take what else is queued on this topic right here.
                drain(_BATCH)
            except BagError:
                self.errors += 1  # closed under us at shutdown
            except OSError as exc:  # disk full, file gone: say so, keep the node alive
                self.errors += 1
                self.get_logger().error(f"writing {self.path} failed: {exc}",
                                        throttle_duration_sec=5.0)

        on_message.drain = drain  # type: ignore[attr-defined]
        on_message.take = take  # type: ignore[attr-defined]
        on_message.write = write  # type: ignore[attr-defined]
        return on_message

    def _on_matched(self, _status: Any) -> None:
        if not self.stopping:
            self.publish_diagnostics()

    def take_all(self) -> None:
        """Take mode: write what every topic's queue holds; diagnostics at once when a
        subscription's publishers changed (what the matched event says in callback mode)."""
        if self._taker is None:  # closed
            return
        # read before the takes: whatever DDS received before it is in this take, so a log
        # time of at most `now` keeps the log times rising from one take to the next
        sim_time = self._sim_time()
        now = self.get_clock().now().nanoseconds if sim_time else time.time_ns()
        changed = False
        batch: list[tuple[int, int, Any, bytes, dict[str, Any]]] = []
        for topic, rec in list(self.recorded.items()):
            callback = rec.sub.callback
            for data, info in callback.take(self.params.depth):
                batch.append((int(info.get("received_timestamp", 0) or 0), len(batch),
                              callback.write, data, info))
            n = rec.sub.get_publisher_count()
            changed |= self._matched.get(topic) != n
            self._matched[topic] = n
        # in the order DDS received them, logged at that time (system time; a message received
        # during the take at `now`) or at the take (sim time: the clock's latest /clock)
        batch.sort(key=lambda item: item[:2])
        try:
            for received, _, write, data, info in batch:
                write(data, info, now if sim_time or received <= 0 else min(received, now))
        except BagError:
            self.errors += 1
        except OSError as exc:
            self.errors += 1
            self.get_logger().error(f"writing {self.path} failed: {exc}",
                                    throttle_duration_sec=5.0)
        if changed:
            self._on_matched(None)

    # ------------------------------------------------------------------ periodic
    def _on_flush_timer(self) -> None:
        try:
            self.writer.maybe_flush()
        except OSError as exc:
            self.errors += 1
            self.get_logger().error(f"writing {self.path} failed: {exc}",
                                    throttle_duration_sec=5.0)

    def publish_diagnostics(self) -> None:
        counts = self.writer.counts()
        st = DiagnosticStatus()
        st.name = f"{self.get_fully_qualified_name()}: recording"
        st.hardware_id = str(self.path)
        if self.errors:
            st.level, st.message = DiagnosticStatus.ERROR, f"{self.errors} write errors"
        elif self.skipped:
            st.level = DiagnosticStatus.WARN
            st.message = f"{len(self.skipped)} matching topics not recorded"
        else:
            st.level = DiagnosticStatus.OK
            st.message = f"recording {len(self.recorded)} topics"
        st.values = [
            kv("output", self.path),
            kv("messages", self.writer.message_count),
            kv("bytes", self.writer.bytes_in),
            kv("flushes", self.writer.flushes),
            kv("unflushed", self.writer.unflushed),
            kv("topics", len(self.recorded)),
            *[kv(f"count {t}", n) for t, n in sorted(counts.items())],
            *[kv(f"publishers {t}", r.sub.get_publisher_count())
              for t, r in sorted(self.recorded.items())],
            *[kv(f"skipped {t}", why) for t, why in sorted(self.skipped.items())],
        ]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self._diag_pub.publish(arr)

    # ------------------------------------------------------------------ run_node hooks
    def on_start(self) -> None:
        self.get_logger().info("ready")

    def on_stop(self, executor: Executor) -> None:
        """Take what DDS already delivered, then close the file."""
        self.stopping = True
        deadline = time.monotonic() + _DRAIN_S
        while time.monotonic() < deadline:
            if self._taker is not None:
                self.take_all()
            executor.spin_once(timeout_sec=0.02)
        self.close()

    def on_close(self, _signum: int | None) -> None:
        self.writer.close()

    def close(self) -> None:
        self.stopping = True
        self.writer.close()
        if self._taker is not None:
            self._taker.destroy_node()
            self._taker = None
        summary = ", ".join(f"{t}: {n}" for t, n in sorted(self.writer.counts().items()))
        self.get_logger().info(f"closed {self.path}: {self.writer.message_count} messages "
                               f"({summary or 'none'})")


def main(argv: list[str] | None = None) -> int:
    # its raw two-argument callbacks (data, message info) fail in rclpy's EventsExecutor
    return run_node(NODE_NAME, RecorderNode, argv, config_errors=(BagError, ValueError),
                    executor="single")


if __name__ == "__main__":
    sys.exit(main())
