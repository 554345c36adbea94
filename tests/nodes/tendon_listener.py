"""Test node: receives ccr_msgs/TendonCommand messages and checks every field.

Prints one "GOT k ..." line per message and exits 0 after --count messages whose
contents match what tendon_talker sends for their number k; exits 1 on a mismatch and
2 when --max-seconds pass first.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ccr_msgs.msg import TendonCommand


def expected(k: int) -> tuple:
    return (
        ["u1", "u2", "u3"],
        [0.5 * k, -float(k), 20.0],
        [1e-4 * k, -2e-4 * k, 0.0],
        [False, k % 2 == 1, True],
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--topic", default="/ccr/tendon_command")
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--max-seconds", type=float, default=30.0)
    args = parser.parse_args(argv)

    rclpy.init()
    node = rclpy.create_node("test_tendon_listener")
    got: list[int] = []
    bad: list[str] = []

    def on_msg(msg: TendonCommand) -> None:
        k = int(msg.header.frame_id.removeprefix("cmd-"))
        seen = (list(msg.names), list(msg.tension), list(msg.displacement), list(msg.saturated))
        if seen != expected(k):
            bad.append(f"message {k}: {seen} != {expected(k)}")
        got.append(k)
        print(f"GOT {k} tension={list(msg.tension)}", flush=True)

    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(TendonCommand, args.topic, on_msg, qos)
    print(f"LISTENER READY domain={os.environ.get('ROS_DOMAIN_ID')}", flush=True)
    deadline = time.monotonic() + args.max_seconds
    rc = 2
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            if bad:
                rc = 1
                break
            if len(got) >= args.count:
                rc = 0
                break
    finally:
        print(f"LISTENER DONE rc={rc} received={len(got)} first={got[:1]} bad={bad[:3]}",
              flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main())
