"""``ccr_vicon_bridge_node``: capture frames -> tip poses and rod midpoint (thin shell, core.py).

Subscribes ccr_common.topics.MARKERS (ccr_msgs/MarkerArray, metres, Vicon frame; best effort,
so it hears either kind of publisher; depth 1, so a frame that arrives while one is processed
replaces the one waiting and the newest is always the next taken), or with ``input:
subject_poses`` SUBJECT_POSES
(geometry_msgs/PoseArray in the capture frame: the base plate's pose, then one per marked tip
in marker-set order; a pose with a non-finite field is a subject not tracked in that frame).
Publishes, for every frame it can answer, TIP_POSES (geometry_msgs/PoseArray, one pose per
marked body in marker-set order) and MIDPOINT (geometry_msgs/PointStamped), both in
``frame_id`` (world) and stamped with the input message's stamp; with ``estimator: chain``
(the default) also CHAIN_ESTIMATE (ccr_msgs/PlantState: the estimated q, qdot, task point,
constraint error and model energies; tension empty) with the same stamp, whenever a midpoint
of that method is published, and with it, at most ``shape_rate`` times a second of stamp time,
SHAPE_ESTIMATE (the estimated chain's backbone curves, ccr_common.shape_markers); and
DIAGNOSTICS once per ``diagnostics_period`` of wall time: per tip (visible markers, fit
residual, stale flag, age), the world frame (state, moves) and the estimator (method, cost, and
the update time from a frame's receipt to its midpoint's publication: median, p99, max,
deadline misses over the 25 Hz period, frames skipped by their frame numbers).
A tip held stale beyond ``stale_timeout`` stops the midpoint (the controller then holds).
Parameters: config/bridge.yaml (params.py). A bad parameter ends the node with exit status 2 and
one line naming it.
Run: ``ccr_vicon_bridge_node --ros-args --params-file src/ccr_vicon_bridge/config/bridge.yaml``.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, PointStamped, PoseArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray as ShapeMarkers

from ccr_common import node as ccr_node
from ccr_common import qos, stamps, topics
from ccr_common.diagnostics import UpdateStats, kv
from ccr_common.poses import matrix_of, pose_msg
from ccr_common.runner import NodeProgram
from ccr_common.shape_markers import shape_markers
from ccr_model.backbone import chain_shape
from ccr_model.config import SystemConfigError
from ccr_model.marker_set import MarkerSetError
from ccr_model.state import ChainState
from ccr_msgs.msg import MarkerArray, PlantState

from .core import BridgeCore, BridgeOutput
from .midpoint import ChainStateEstimate, EstimatorConfigError
from .params import NODE_NAME, SCHEMA, BridgeParams


def chain_estimate_msg(state: ChainStateEstimate, midpoint: np.ndarray, stamp,
                       frame_id: str) -> PlantState:
    """The chain estimator's state as a PlantState (no tensions: the bridge does not know them)."""
    msg = PlantState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.q = state.q.tolist()
    msg.qdot = state.qdot.tolist()
    x, y, z = midpoint.tolist()
    msg.midpoint = Point(x=x, y=y, z=z)
    msg.constraint_error = state.constraint_error
    msg.kinetic_energy = state.kinetic_energy
    msg.potential_energy = state.potential_energy
    return msg


#: s, the capture period an update's duration is judged against (the rig's 25 Hz)
UPDATE_DEADLINE = 0.04


class BridgeNode(Node):
    def __init__(self, **options: Any) -> None:
        """``options``: rclpy Node options (ccr_container gives each node its own cli_args)."""
        super().__init__(NODE_NAME, **options)
        self.params: BridgeParams = ccr_node.declare(self, SCHEMA, BridgeParams.from_mapping)
        self.core = BridgeCore(self.params)
        self.core.estimator.warm_up()  # the first frame as fast as the others
        p = self.params
        self.pub_mid = self.create_publisher(PointStamped, topics.MIDPOINT,
                                             qos.sensor_publisher())
        self.pub_tips = self.create_publisher(PoseArray, topics.TIP_POSES, qos.sensor_publisher())
        self.pub_chain = (self.create_publisher(PlantState, topics.CHAIN_ESTIMATE,
                                                qos.sensor_publisher())
                          if p.estimator == "chain" else None)
        self.pub_shape = (self.create_publisher(ShapeMarkers, topics.SHAPE_ESTIMATE,
                                                qos.reliable())
                          if p.estimator == "chain" and p.shape_rate > 0.0 else None)
        self._next_shape = -float("inf")  # stamp (s) from which the next shape is due
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.reliable())
        if p.input == "markers":
            self.create_subscription(MarkerArray, topics.MARKERS, self._on_markers,
                                     qos.newest_sample())
        else:
            self.create_subscription(PoseArray, topics.SUBJECT_POSES, self._on_poses,
                                     qos.newest_sample())
        #: wall time from a frame's receipt to its midpoint's publication
        self.stats = UpdateStats(deadline=UPDATE_DEADLINE)
        self._skipped_seen = 0
        self.create_timer(p.diagnostics_period, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.refused = 0
        self.last_reason = ""
        self.last_stamp = None
        self.get_logger().info(
            f"ready: input={p.input} estimator={p.estimator} system={p.system_path} "
            f"markers={p.marker_set_path} tips={list(self.core.marker_set.bodies)}")

    def _on_markers(self, msg: MarkerArray) -> None:
        received = time.monotonic()
        n = len(msg.names)
        if len(msg.positions) != n or len(msg.occluded) != n:
            self.refused += 1
            self.get_logger().error("marker frame refused: names, positions and occluded "
                                    "differ in length", throttle_duration_sec=1.0)
            return
        pos = np.array([[p.x, p.y, p.z] for p in msg.positions], dtype=float).reshape(-1, 3)
        seen = ~np.array(msg.occluded, dtype=bool)
        if not np.all(np.isfinite(pos[seen])):
            self.refused += 1
            self.get_logger().error("marker frame refused: a visible marker's position is NaN "
                                    "or inf", throttle_duration_sec=1.0)
            return
        out = self.core.process(list(msg.names), pos, np.array(msg.occluded, dtype=bool),
                                stamps.to_seconds(msg.header.stamp), int(msg.frame_number))
        skipped = self.core.counters.frames_skipped
        self.stats.skipped(skipped - self._skipped_seen)
        self._skipped_seen = skipped
        self._publish(msg.header.stamp, out, received)

    def _on_poses(self, msg: PoseArray) -> None:
        received = time.monotonic()
        want = 1 + len(self.core.tips)
        if len(msg.poses) != want:
            self.refused += 1
            self.get_logger().error(
                f"{topics.SUBJECT_POSES}: expected {want} poses (base plate, "
                f"{', '.join(st.body for st in self.core.tips)}), got {len(msg.poses)}",
                throttle_duration_sec=1.0)
            return
        poses = [matrix_of(p) for p in msg.poses]
        out = self.core.process_poses(poses[0], list(poses[1:]),
                                      stamps.to_seconds(msg.header.stamp))
        self._publish(msg.header.stamp, out, received)

    def _publish_shape(self, stamp, out: BridgeOutput) -> None:
        t = out.stamp
        if t < self._next_shape - 1e-9:
            return
        # on the rate's grid, so frames between grid points do not slow the rate down; after a
        # gap (no midpoint for a while) the grid starts again from this frame
        period = 1.0 / self.params.shape_rate
        late = t - self._next_shape
        self._next_shape = self._next_shape + period if late < period else t + period
        chain = self.core.chain
        shape = chain_shape(chain, ChainState(chain, out.chain_state.q))
        self.pub_shape.publish(shape_markers(shape, stamp, self.params.frame_id, "estimate"))

    def _publish(self, stamp, out: BridgeOutput, received: float) -> None:
        fid = self.params.frame_id
        if out.tip_poses is not None:
            arr = PoseArray()
            arr.header.stamp = stamp
            arr.header.frame_id = fid
            arr.poses = [pose_msg(g) for g in out.tip_poses]
            self.pub_tips.publish(arr)
        if out.midpoint is not None:
            mid = PointStamped()
            mid.header.stamp = stamp
            mid.header.frame_id = fid
            x, y, z = out.midpoint.tolist()
            mid.point = Point(x=x, y=y, z=z)
            self.pub_mid.publish(mid)
            self.stats.record(time.monotonic() - received)
            if self.pub_chain is not None and out.chain_state is not None:
                self.pub_chain.publish(chain_estimate_msg(out.chain_state, out.midpoint, stamp,
                                                          fid))
            if self.pub_shape is not None and out.chain_state is not None:
                self._publish_shape(stamp, out)
        elif out.reason != self.last_reason:
            self.get_logger().warning(f"no midpoint: {out.reason}")
        self.last_reason = out.reason

    def _publish_diagnostics(self) -> None:
        core = self.core
        c = core.counters
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        me = self.get_fully_qualified_name()  # tells rigs apart on the global /diagnostics
        for st in core.tips:
            s = DiagnosticStatus(name=f"{me}: tip {st.body}", hardware_id="vicon")
            fit = st.last_fit
            if st.g_world is None:
                s.level, s.message = DiagnosticStatus.WARN, "never fitted"
            elif st.stale:
                s.level = DiagnosticStatus.WARN
                s.message = f"stale ({fit.status if fit else 'no frame'}), holding the last pose"
            else:
                s.level, s.message = DiagnosticStatus.OK, "tracking"
            res = None if fit is None or fit.residual is None else 1e3 * fit.residual
            s.values = [
                kv("visible_markers", 0 if fit is None else fit.visible),
                kv("fit_residual_mm", "none" if res is None else f"{res:.3f}"),
                kv("stale", st.stale),
                kv("age_s", f"{st.age:.4f}"),
                kv("fits", st.fits),
                kv("rejected", st.rejected),
                kv("too_few", st.too_few),
            ]
            arr.status.append(s)
        w = core.world
        s = DiagnosticStatus(name=f"{me}: base frame", hardware_id="vicon")
        if not w.ready:
            s.level, s.message = DiagnosticStatus.WARN, "waiting for the base markers"
        elif w.moves:
            s.level = DiagnosticStatus.WARN
            s.message = f"base plate moved {w.moves} time(s): world frame re-estimated"
        else:
            s.level, s.message = DiagnosticStatus.OK, w.state
        T = w.T_vw
        s.values = [kv("state", w.state), kv("moves", w.moves),
                    kv("deviation_mm", f"{1e3 * w.last_deviation:.3f}"),
                    kv("world_to_vicon", "none" if T is None else
                        np.round(T, 6).tolist())]
        arr.status.append(s)
        s = DiagnosticStatus(name=f"{me}: midpoint", hardware_id="vicon")
        cost = np.array(c.cost, dtype=float)
        if c.fallbacks:
            s.level = DiagnosticStatus.WARN
            used = ("midpoint withheld" if self.params.model_fallback == "withhold"
                    else "chord used")
            s.message = f"model solve failed {c.fallbacks} time(s): {used}"
        elif self.last_reason:
            s.level, s.message = DiagnosticStatus.WARN, f"no midpoint: {self.last_reason}"
        else:
            s.level, s.message = DiagnosticStatus.OK, "publishing"
        s.values = [
            kv("estimator", self.params.estimator),
            kv("last_method", "none" if core.last_estimate is None
                else core.last_estimate.method),
            kv("clamp_error_mm", "none" if core.last_estimate is None
                else f"{1e3 * core.last_estimate.clamp_error:.3f}"),
            kv("cost_median_ms", f"{1e3 * np.median(cost):.3f}" if cost.size else "none"),
            kv("cost_max_ms", f"{1e3 * cost.max():.3f}" if cost.size else "none"),
            kv("frames", c.frames),
            kv("midpoints", c.midpoints),
            kv("withheld", c.withheld),
            kv("fallbacks", c.fallbacks),
            kv("frame_gaps", c.frame_gaps),
            kv("refused", self.refused),
            *self.stats.key_values(),
        ]
        arr.status.append(s)
        self.pub_diag.publish(arr)


#: the executable (main) and a ccr_container's way to run this node
PROGRAM = NodeProgram("ccr_vicon_bridge_node", BridgeNode,
                      config_errors=(MarkerSetError, SystemConfigError, EstimatorConfigError,
                                     ValueError, FileNotFoundError))


def main(argv: list[str] | None = None) -> int:
    # a stop never raises inside a midpoint solve (run_node's stop flag): an interrupt in the
    # middle of scipy's least squares would end the node with exit 1
    return PROGRAM.main(argv)


if __name__ == "__main__":
    sys.exit(main())
