"""``ccr_vicon_source_node``: publishes what a capture source gives (sources.py).

Backends (parameter ``backend``): ``motioncapture`` (rigid-body poses through the
``motioncapture`` wheel, ``mocap_type`` naming the system: /ccr/vicon/subject_poses,
geometry_msgs/PoseArray in the capture frame, one pose per entry of ``subjects`` in that order,
all fields NaN for a subject not tracked in the frame; each new library frame is published at
the next ``rate`` tick), ``datastream`` (a live Vicon through the optional
``pyvicon-datastream`` wrapper; polled at ``rate`` Hz, reconnecting with backoff) and ``csv``
(replays ``csv_file`` at ``rate`` frames per second; at the end it stops with exit status 0 unless
``loop``). Positions go out in metres in the Vicon frame (``frame_id``), stamped with the node's
clock at publication, frame numbers passed through; with ``wait_for_subscribers`` it starts
only once that many subscribers are on the topic (or after ``wait_timeout``). /diagnostics
once a second: backend, connection, frames published. A bad parameter, a missing backend or
an unreadable capture end the node with exit status 2 and one line saying why.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, Pose, PoseArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ccr_common import node as ccr_node
from ccr_common import qos, topics
from ccr_common.diagnostics import kv
from ccr_common.poses import pose_msg
from ccr_common.runner import NodeProgram
from ccr_msgs.msg import MarkerArray

from .source_params import NODE_NAME, SCHEMA, validate
from .sources import (
    CsvSource,
    DataStreamSource,
    MarkerSource,
    MotionCaptureSource,
    PoseFrame,
    RawFrame,
    SourceError,
    to_metres,
)

_UNTRACKED = float("nan")


def make_source(p: dict[str, Any]) -> MarkerSource | MotionCaptureSource:
    if p["backend"] == "csv":
        return CsvSource(p["csv_file"], loop=p["loop"])
    if p["backend"] == "motioncapture":
        return MotionCaptureSource(p["mocap_type"], p["host"], p["subjects"],
                                   p["mocap_options"], backoff_initial=p["reconnect_initial"],
                                   backoff_max=p["reconnect_max"])
    return DataStreamSource(p["host"], p["subjects"], backoff_initial=p["reconnect_initial"],
                            backoff_max=p["reconnect_max"])


class SourceNode(Node):
    def __init__(self, **options: Any) -> None:
        """``options``: rclpy Node options (ccr_container gives each node its own cli_args)."""
        super().__init__(NODE_NAME, **options)
        self.p = ccr_node.declare(self, SCHEMA, validate)
        self.source = make_source(self.p)
        self.source.connect()
        self.poses = self.p["backend"] == "motioncapture"
        self.topic = topics.SUBJECT_POSES if self.poses else topics.MARKERS
        self.pub = self.create_publisher(PoseArray if self.poses else MarkerArray, self.topic,
                                         qos.sensor_publisher())
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.reliable())
        self.published = 0
        self.done = False
        # a replay started with its consumers would otherwise play its first frames (or all
        # of a short capture) before discovery has matched them
        self.waiting = self.p["wait_for_subscribers"] > 0
        self.wait_until = time.monotonic() + self.p["wait_timeout"]
        self.create_timer(1.0 / self.p["rate"], self._tick)
        self.create_timer(1.0, self._diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"ready: backend={self.p['backend']} rate={self.p['rate']:g} Hz")

    def _tick(self) -> None:
        if self.waiting:
            if (self.count_subscribers(self.topic) < self.p["wait_for_subscribers"]
                    and time.monotonic() < self.wait_until):
                return
            self.waiting = False
            self.get_logger().info(f"{self.count_subscribers(self.topic)} subscriber(s) on "
                                   f"{self.topic}: publishing")
        frame = self.source.next_frame()
        if frame is None:
            if isinstance(self.source, CsvSource) and self.source.finished and not self.done:
                self.done = True
                self.get_logger().info(f"replay finished after {self.published} frames")
            return
        if isinstance(frame, PoseFrame):
            self.pub.publish(self._pose_array(frame))
        else:
            self.pub.publish(self._marker_array(frame))
        self.published += 1

    def _pose_array(self, frame: PoseFrame) -> PoseArray:
        msg = PoseArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.p["frame_id"]
        for g in frame.poses:
            if np.all(np.isfinite(g)):
                msg.poses.append(pose_msg(g))
            else:
                p = Pose()
                p.position.x = p.position.y = p.position.z = _UNTRACKED
                p.orientation.x = p.orientation.y = p.orientation.z = _UNTRACKED
                p.orientation.w = _UNTRACKED
                msg.poses.append(p)
        return msg

    def _marker_array(self, frame: RawFrame) -> MarkerArray:
        names, pos, occ, number = to_metres(frame)
        msg = MarkerArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.p["frame_id"]
        msg.names = names
        msg.positions = [Point(x=a, y=b, z=c) for a, b, c in pos.tolist()]
        msg.occluded = occ.tolist()
        msg.frame_number = number
        return msg

    def _diagnostics(self) -> None:
        # the fully qualified name tells rigs apart on the global /diagnostics
        s = DiagnosticStatus(name=f"{self.get_fully_qualified_name()}: {self.p['backend']}",
                             hardware_id="vicon")
        src = self.source
        connected = getattr(src, "connected", True)
        if not connected:
            s.level = DiagnosticStatus.WARN
            s.message = f"not connected: {getattr(src, 'last_error', '')}"
        else:
            s.level = DiagnosticStatus.OK
            s.message = "replay finished" if self.done else "streaming"
        s.values = [kv("frames_published", self.published), kv("connected", connected)]
        if isinstance(src, MotionCaptureSource):
            # frames the library delivered (more than published when it outpaces ``rate``)
            s.values += [kv("mocap_type", src.mocap_type), kv("frames_received", src.frames),
                         kv("connects", src.connects), kv("failures", src.failures),
                         kv("last_error", src.last_error or "none")]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [s]
        self.pub_diag.publish(arr)


    # ------------------------------------------------------------------ run_node hooks
    def finished(self) -> bool:
        return self.done

    def on_close(self, _signum: int | None) -> None:
        self.source.close()


#: the executable (main) and a ccr_container's way to run this node
PROGRAM = NodeProgram("ccr_vicon_source_node", SourceNode, config_errors=(SourceError,))


def main(argv: list[str] | None = None) -> int:
    return PROGRAM.main(argv)


if __name__ == "__main__":
    sys.exit(main())
