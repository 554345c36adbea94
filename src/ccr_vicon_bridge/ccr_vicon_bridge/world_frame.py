"""The world frame in the Vicon frame, measured from the three base-plate markers.

No ROS here. The base plate's frame (ccr_model.marker_set.base_frame: origin p0, x along
p1 - p0, z = x cross (p2 - p0)) is the world frame (docs/hardware.md). The plate does not move,
so its markers are averaged over the first ``latch_frames`` frames in which all three are
visible, and the frame of the averaged positions is latched (averaging the points, then building
the frame, keeps the result a proper rigid transform). Every later complete frame within
``move_bound`` of the latched positions refines the average, up to ``max_frames`` frames (the
world frame's error, which biases every tip pose alike, keeps shrinking as 1/sqrt(frames)); a
frame farther away is not averaged in; when a marker sits more than ``move_bound`` metres away for
``latch_frames`` consecutive frames, the plate (or the Vicon calibration) has moved: the frame
is re-estimated from the new positions and the move is counted (diagnostics WARN). A single
outlying frame (a ghost marker) does not count as a move.
"""

from __future__ import annotations

import numpy as np

from ccr_model.marker_set import MarkerSet, base_frame

#: states of the estimator
WAITING, LATCHED, MOVING = "waiting", "latched", "moving"


class WorldFrameEstimator:
    """Latches T_vw (the world frame's pose in the Vicon frame) from base-marker frames."""

    def __init__(self, marker_set: MarkerSet, latch_frames: int, move_bound: float,
                 max_frames: int | None = None) -> None:
        if latch_frames < 1:
            raise ValueError("latch_frames must be >= 1")
        self.max_frames = max(int(max_frames or latch_frames), int(latch_frames))
        self._ref_sum = np.zeros((3, 3))
        self._ref_count = 0
        self.marker_set = marker_set
        self.latch_frames = int(latch_frames)
        self.move_bound = float(move_bound)
        self._world_frame_inv = np.linalg.inv(base_frame(*marker_set.base_points))
        self._sum = np.zeros((3, 3))
        self._count = 0
        self._latched_points: np.ndarray | None = None
        self.T_vw: np.ndarray | None = None
        self.T_wv: np.ndarray | None = None
        self.moves = 0
        self.last_deviation = 0.0  # m, largest marker distance from the latched positions
        self.frames_seen = 0

    @property
    def state(self) -> str:
        if self.T_vw is None:
            return WAITING
        return MOVING if self._count else LATCHED

    @property
    def ready(self) -> bool:
        return self.T_wv is not None

    def update(self, points: np.ndarray | None) -> None:
        """Feed one frame's base markers (3, 3) in the Vicon frame, or None if any is occluded."""
        if points is None:
            return
        p = np.asarray(points, dtype=float)
        if p.shape != (3, 3) or not np.all(np.isfinite(p)):
            return
        self.frames_seen += 1
        if self._latched_points is not None:
            dev = float(np.linalg.norm(p - self._latched_points, axis=1).max())
            self.last_deviation = dev
            if dev <= self.move_bound:
                # within the bound: a transient outlier before this was not a move
                self._sum[:] = 0.0
                self._count = 0
                if self._ref_count < self.max_frames:
                    self._ref_sum += p
                    self._ref_count += 1
                    self._latch(self._ref_sum / self._ref_count)
                return
        self._sum += p
        self._count += 1
        if self._count >= self.latch_frames:
            moved = self._latched_points is not None
            if self._latch(self._sum / self._count):
                self.moves += int(moved)
                self._ref_sum = self._sum.copy()
                self._ref_count = self._count
            self._sum[:] = 0.0
            self._count = 0

    def _latch(self, avg: np.ndarray) -> bool:
        try:
            frame = base_frame(*avg)
        except ValueError:
            return False
        self._latched_points = avg
        self.T_vw = frame @ self._world_frame_inv
        self.T_wv = np.linalg.inv(self.T_vw)
        return True

    def to_world(self, points_vicon: np.ndarray) -> np.ndarray:
        """Points (k, 3) from the Vicon frame to the world frame (needs ready)."""
        T = self.T_wv
        if T is None:
            raise RuntimeError("world frame not latched yet")
        return np.asarray(points_vicon, dtype=float) @ T[:3, :3].T + T[:3, 3]
