"""Test node: publishes numbered ccr_msgs/TendonCommand messages until stopped.

Message k (k = 0, 1, ...) carries header.frame_id = "cmd-k", names u1..u3,
tension = [0.5 k, -k, 20.0], displacement = [1e-4 k, -2e-4 k, 0.0] and
saturated = [False, k % 2 == 1, True], so a listener can check every field.
Exits by itself after --max-seconds (bounded even if nobody stops it).
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ccr_msgs.msg import TendonCommand


def make_command(k: int) -> TendonCommand:
    msg = TendonCommand()
    msg.header.frame_id = f"cmd-{k}"
    msg.names = ["u1", "u2", "u3"]
    msg.tension = [0.5 * k, -float(k), 20.0]
    msg.displacement = [1e-4 * k, -2e-4 * k, 0.0]
    msg.saturated = [False, k % 2 == 1, True]
    return msg


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--topic", default="/ccr/tendon_command")
    parser.add_argument("--rate", type=float, default=50.0, help="Hz")
    parser.add_argument("--max-seconds", type=float, default=30.0)
    args = parser.parse_args(argv)

    rclpy.init()
    node = rclpy.create_node("test_tendon_talker")
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(TendonCommand, args.topic, qos)
    print("TALKER READY", flush=True)
    k = 0
    deadline = time.monotonic() + args.max_seconds
    try:
        while rclpy.ok() and time.monotonic() < deadline:
            pub.publish(make_command(k))
            k += 1
            rclpy.spin_once(node, timeout_sec=1.0 / args.rate)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(f"TALKER SENT {k}", flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
