"""``python -m studies.bench_recorder``: how many messages/s the recording path sustains.

Two measurements, printed as a table:

1. BagWriter alone (in this process, no DDS): serialized ccr_msgs/PlantState messages (the
   n = 16 state, ~400 bytes) written with zstd chunks flushed every second.
2. ccr_recorder end to end: the recorder runs as its own process (as in use); this process
   publishes PointStamped (reliable, depth 1000) on one topic per stage at a fixed rate for
   ``--seconds`` s, then reads the finished bag and counts what arrived. A stage is lossless
   when every message is in the file; the sustained rate is the highest lossless stage.

The run uses its own ROS domain id (random, or ROS_DOMAIN_ID if set) and localhost discovery.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ccr_bringup.bag_reader import BagReader
from ccr_bringup.bag_writer import BagWriter
from studies.process_cpu import cpu_seconds


def bench_writer(count: int, tmp: Path) -> dict[str, float]:
    from rclpy.serialization import serialize_message

    from ccr_msgs.msg import PlantState

    msg = PlantState()
    msg.q = [0.01 * k for k in range(16)]
    msg.qdot = [0.001 * k for k in range(16)]
    msg.tension = [1.0, 2.0, 3.0]
    data = serialize_message(msg)
    path = tmp / "writer.mcap"
    t0 = time.perf_counter()
    with BagWriter(path, flush_period=1.0, flush_messages=100_000) as w:
        for i in range(count):
            w.write("/ccr/plant_state", "ccr_msgs/msg/PlantState", data, i * 1000, i * 1000)
            if i % 1000 == 0:
                w.maybe_flush()
    dt = time.perf_counter() - t0
    return {"messages": count, "seconds": dt, "rate": count / dt, "bytes": len(data),
            "file_bytes": path.stat().st_size}


def bench_end_to_end(rates: list[int], seconds: float, tmp: Path, take_period: float = 0.0
                     ) -> tuple[list[dict[str, float]], float]:
    """The stages' rows, and the recorder's CPU seconds over all of them."""
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    out = tmp / "e2e.mcap"
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    exe = Path(sys.executable).parent / "ccr_recorder"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "ccr_bringup.recorder_node"]
    log = open(tmp / "recorder.log", "w")  # noqa: SIM115 - closed below
    rec = subprocess.Popen([*cmd, "--ros-args", "-p", f"output:={out}",
                            "-p", "topics:=[/bench/*]", "-p", "discovery_period:=0.2",
                            "-p", f"take_period:={take_period}"],
                           env=env, stdout=log, stderr=subprocess.STDOUT,
                           start_new_session=True)
    sent: dict[str, tuple[int, int, float]] = {}
    rclpy.init()
    node = rclpy.create_node("ccr_bench_publisher")
    cpu0 = cpu = 0.0
    try:
        for rate in rates:
            topic = f"/bench/rate_{rate}"
            pub = node.create_publisher(PointStamped, topic, QoSProfile(
                depth=1000, reliability=ReliabilityPolicy.RELIABLE))
            deadline = time.monotonic() + 30.0
            while pub.get_subscription_count() < 1:
                if time.monotonic() > deadline or rec.poll() is not None:
                    raise RuntimeError(f"the recorder never subscribed {topic}; see "
                                       f"{tmp / 'recorder.log'}")
                time.sleep(0.02)
            time.sleep(0.2)
            if not cpu0:
                cpu0 = cpu_seconds(rec.pid)
            n = int(rate * seconds)
            msg = PointStamped()
            t0 = time.monotonic()
            for i in range(n):
                target = t0 + i / rate
                while True:
                    left = target - time.monotonic()
                    if left <= 0:
                        break
                    if left > 0.0005:
                        time.sleep(left - 0.0003)
                msg.point.x = float(i)
                pub.publish(msg)
            achieved = n / max(time.monotonic() - t0, 1e-9)
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
            sent[topic] = (rate, n, achieved)
            time.sleep(0.5)
        cpu = cpu_seconds(rec.pid) - cpu0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        os.killpg(rec.pid, signal.SIGINT)
        try:
            rec.wait(timeout=20.0)
        except subprocess.TimeoutExpired:
            os.killpg(rec.pid, signal.SIGKILL)
        log.close()
    summary = BagReader(out).summary()
    rows = []
    for topic, (rate, n, achieved) in sent.items():
        got = summary.topics.get(topic)
        count = got.count if got else 0
        times = [m.log_time for m in BagReader(out).raw_messages([topic])]
        recv_rate = (len(times) - 1) / ((times[-1] - times[0]) * 1e-9) if len(times) > 1 else 0
        rows.append({"rate": rate, "sent": n, "publish_rate": achieved, "recorded": count,
                     "receive_rate": recv_rate, "lost": n - count})
    return rows, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--writer-messages", type=int, default=200_000)
    ap.add_argument("--rates", default="500,1000,2000,4000,8000",
                    help="publish rates (Hz) of the end-to-end stages, comma-separated")
    ap.add_argument("--seconds", type=float, default=3.0, help="length of each stage")
    ap.add_argument("--take-period", type=float, default=0.0,
                    help="the recorder's take_period (s; 0: a callback per message)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="ccr-bench-recorder-") as d:
        tmp = Path(d)
        w = bench_writer(args.writer_messages, tmp)
        print(f"BagWriter (in process, {w['bytes']} B PlantState, zstd): "
              f"{w['rate']:,.0f} messages/s ({w['messages']} in {w['seconds']:.2f} s), "
              f"file {w['file_bytes'] / 1e6:.2f} MB for "
              f"{w['messages'] * w['bytes'] / 1e6:.2f} MB of CDR")
        rows, cpu = bench_end_to_end([int(r) for r in args.rates.split(",")], args.seconds,
                                     tmp, args.take_period)
    print(f"ccr_recorder end to end (own process, reliable PointStamped, one topic per stage, "
          f"take_period {args.take_period:g} s):")
    print(f"{'target Hz':>10} {'published Hz':>13} {'sent':>7} {'recorded':>9} {'lost':>6} "
          f"{'received Hz':>12}")
    for r in rows:
        print(f"{r['rate']:>10} {r['publish_rate']:>13.0f} {r['sent']:>7} {r['recorded']:>9} "
              f"{r['lost']:>6} {r['receive_rate']:>12.0f}")
    lossless = [r["publish_rate"] for r in rows if r["lost"] == 0]
    best = max(lossless) if lossless else 0.0
    print(f"sustained (highest lossless stage): {best:,.0f} messages/s")
    total = sum(r["recorded"] for r in rows)
    print(f"the recorder's CPU over the stages: {cpu:.2f} s, {1e6 * cpu / max(total, 1):.0f} us "
          f"per recorded message (the pauses between stages included)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
