"""A second controller left running on a laptop: publishes fresh tendon commands (all zero
displacements, stamped now) at 25 Hz on ccr/tendon_command as node `laptop_controller`, until
stopped or --max-seconds (bounded even if nobody stops it)."""

from __future__ import annotations

import argparse
import signal
import sys
import time

import rclpy
from rclpy.signals import SignalHandlerOptions

from ccr_common import qos, topics
from ccr_msgs.msg import TendonCommand


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--max-seconds", type=float, default=60.0)
    args = parser.parse_args(argv)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("laptop_controller")
    pub = node.create_publisher(TendonCommand, topics.TENDON_COMMAND, qos.reliable())
    print("INTRUDER PUBLISHING", flush=True)
    t_end = time.monotonic() + args.max_seconds
    while not stop and time.monotonic() < t_end:
        msg = TendonCommand()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.names = ["u1", "u2", "u3"]
        msg.displacement = [0.0, 0.0, 0.0]
        msg.tension = [0.0, 0.0, 0.0]
        msg.saturated = [False, False, False]
        pub.publish(msg)
        time.sleep(0.04)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
