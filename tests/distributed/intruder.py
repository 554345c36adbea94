"""A second controller left running on a laptop: publishes fresh tendon commands (all zero
displacements, stamped now) at 25 Hz on ccr/tendon_command as node `laptop_controller`, until
stopped or --max-seconds (bounded even if nobody stops it).

It prints `SENT <stamp ns>` for each command, and `SEES <CLOCK_MONOTONIC>` once its graph
shows the subscription of --watch-node on the command topic: from then on the two
participants know each other's endpoints (DDS exchanges them both ways at once), so the
watched node can tell this publisher is there. A laptop's Fast DDS as shipped: nothing of the
rig's launcher configuration.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

import rclpy
from rclpy.signals import SignalHandlerOptions

from ccr_common import qos, stamps, topics
from ccr_msgs.msg import TendonCommand


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--max-seconds", type=float, default=60.0)
    parser.add_argument("--watch-node", default="ccr_dynamixel_driver")
    args = parser.parse_args(argv)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("laptop_controller")
    pub = node.create_publisher(TendonCommand, topics.TENDON_COMMAND, qos.reliable())
    topic = node.resolve_topic_name(topics.TENDON_COMMAND)
    print("INTRUDER PUBLISHING", flush=True)
    seen = False
    t_end = time.monotonic() + args.max_seconds
    while not stop and time.monotonic() < t_end:
        if not seen and any(i.node_name == args.watch_node
                            for i in node.get_subscriptions_info_by_topic(topic)):
            seen = True
            print(f"SEES {time.monotonic():.6f}", flush=True)
        msg = TendonCommand()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.names = ["u1", "u2", "u3"]
        msg.displacement = [0.0, 0.0, 0.0]
        msg.tension = [0.0, 0.0, 0.0]
        msg.saturated = [False, False, False]
        pub.publish(msg)
        print(f"SENT {stamps.to_ns(msg.header.stamp)}", flush=True)
        time.sleep(0.04)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
