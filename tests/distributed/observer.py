"""A person watching at one PC: subscribes to the given topics and prints one JSON line per
message received: {"t": CLOCK_MONOTONIC at receipt (the same clock as the test's, whatever
the network namespace), "topic": ..., "msg": the message's fields}. Runs until stopped or
--max-seconds (bounded even if nobody stops it).

One process per host: Fast DDS works out a process's host identity and addresses once, from
the network namespace its first participant was made in, so participants of one process in
several namespaces do not work.

    observer.py --name control_observer ccr/midpoint:geometry_msgs/msg/PointStamped:best_effort
"""

from __future__ import annotations

import argparse
import array
import importlib
import json
import signal
import sys
import time
from typing import Any

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def fields(value: Any) -> Any:
    """A message as plain JSON values (bytes: an int, arrays: lists)."""
    if hasattr(value, "get_fields_and_field_types"):
        return {k: fields(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if isinstance(value, (bytes, bytearray)):
        return value[0] if len(value) == 1 else list(value)
    if isinstance(value, (list, tuple, array.array)) or hasattr(value, "tolist"):
        items = value.tolist() if hasattr(value, "tolist") else list(value)
        return [fields(v) for v in items]
    return value


def message_type(name: str) -> Any:
    pkg, _, cls = name.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), cls)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--name", default="observer")
    parser.add_argument("--max-seconds", type=float, default=900.0)
    parser.add_argument("topics", nargs="+", metavar="TOPIC:TYPE:reliable|best_effort")
    args = parser.parse_args(argv)
    stop: list[int] = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(args.name)
    out = sys.stdout

    def on(topic: str):
        def callback(msg: Any) -> None:
            out.write(json.dumps({"t": time.monotonic(), "topic": topic, "msg": fields(msg)})
                      + "\n")
        return callback

    for spec in args.topics:
        topic, type_name, rel = spec.split(":")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE
                         if rel == "reliable" else ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(message_type(type_name), topic, on(topic), qos)
    print(json.dumps({"t": time.monotonic(), "topic": "", "msg": "OBSERVING"}), flush=True)
    end = time.monotonic() + args.max_seconds
    last_flush = 0.0
    while not stop and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() - last_flush > 0.1:
            out.flush()
            last_flush = time.monotonic()
    out.flush()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
