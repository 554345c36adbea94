"""The bridge without ROS: marker frames in, world-frame tip poses and the rod midpoint out.

Per frame (positions in metres in the Vicon frame, occlusion flags, a stamp in seconds):

1. the base markers feed the world-frame estimator (world_frame.py); nothing is published until
   it has latched;
2. each marked tip's visible markers are fitted to its template (rigid_fit.py). A fit with
   fewer than 3 visible markers, or one rejected by the residual gate, leaves the tip's last
   pose in place, flagged stale, aged by the stamps;
3. once every tip has a pose, the tip poses (world frame, marker-set order) are output; if no
   tip is older than ``stale_timeout`` the midpoint estimator (midpoint.py) runs on them and its
   task point is output; the ``chain`` estimator also gives the chain state (q, qdot), output
   with it. Its filter restarts on a frame with a held (stale) tip and on the first frame after
   one or after a frame without an estimate. Nothing non-finite is ever output.

``process_poses`` takes a capture system's rigid-body poses instead of markers (the base plate
and each tip as a subject): the base pose feeds the same world-frame estimator through the
plate markers' places, each tracked tip pose takes the place of a fit, and 3. is the same.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ccr_model.config import load_system
from ccr_model.marker_set import MarkerSet, load_marker_set

from .midpoint import ChainStateEstimate, Estimate, make_estimator, rod_clamps
from .params import BridgeParams
from .rigid_fit import TipFit, fit_tip
from .world_frame import WorldFrameEstimator


@dataclass
class TipState:
    """What the bridge knows about one tip."""

    body: str
    g_world: np.ndarray | None = None
    last_good_stamp: float | None = None
    last_fit: TipFit | None = None
    stale: bool = True
    age: float = float("inf")
    fits: int = 0
    rejected: int = 0
    too_few: int = 0


@dataclass
class BridgeOutput:
    """One frame's results (None: not published this frame)."""

    stamp: float
    tip_poses: list[np.ndarray] | None
    midpoint: np.ndarray | None
    estimate: Estimate | None
    reason: str = ""  # why there is no midpoint
    chain_state: ChainStateEstimate | None = None  # the chain estimator's (q, qdot)


@dataclass
class Counters:
    frames: int = 0
    midpoints: int = 0
    withheld: int = 0
    fallbacks: int = 0
    frame_gaps: int = 0
    frames_skipped: int = 0  # frames missing between the numbers of those received
    cost: deque = field(default_factory=lambda: deque(maxlen=200))


class BridgeCore:
    """Marker frames -> tip poses and midpoint, with the stale and base-frame logic."""

    def __init__(self, params: BridgeParams, marker_set: MarkerSet | None = None) -> None:
        self.params = params
        self.marker_set = load_marker_set(params.marker_set_path) if marker_set is None \
            else marker_set
        chain = self.chain = load_system(params.system_path)
        self.marker_set.check_bodies([b.name for b in chain.bodies])
        _, base, tip = rod_clamps(chain)
        for clamp in (base, tip):
            if clamp.body not in self.marker_set.bodies:
                raise ValueError(f"{self.marker_set.source}: the rod is clamped to '{clamp.body}'"
                                 f"'s tip, which carries no markers (marked: "
                                 f"{list(self.marker_set.bodies)})")
        self.estimator = make_estimator(
            params.estimator, chain, params.inertia_scale, params.rotation_weight,
            {t.body: t.points for t in self.marker_set.tips}, params.filter_bandwidth)
        self.world = WorldFrameEstimator(self.marker_set, params.base_frame_frames,
                                         params.base_move_bound, params.base_frame_max_frames)
        self.tips = [TipState(t.body) for t in self.marker_set.tips]
        self.counters = Counters()
        self.last_frame_number: int | None = None
        self._index_key: tuple[str, ...] | None = None
        self._index: np.ndarray = np.zeros(0, dtype=int)
        self.last_estimate: Estimate | None = None
        self._fresh_frame = -1  # the last frame estimated with every tip freshly fitted

    def _rows(self, names: tuple[str, ...]) -> np.ndarray:
        """Row of each marker-set label in the message (-1: absent, read as occluded)."""
        if names != self._index_key:
            where = {n: i for i, n in enumerate(names)}
            self._index = np.array([where.get(n, -1) for n in self.marker_set.names], dtype=int)
            self._index_key = names
        return self._index

    def process(self, names: list[str] | tuple[str, ...], positions: np.ndarray,
                occluded: np.ndarray, stamp: float, frame_number: int | None = None
                ) -> BridgeOutput:
        c = self.counters
        c.frames += 1
        if frame_number is not None:
            if self.last_frame_number is not None and frame_number > self.last_frame_number + 1:
                c.frame_gaps += 1
                c.frames_skipped += frame_number - self.last_frame_number - 1
            self.last_frame_number = frame_number
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        occ = np.asarray(occluded, dtype=bool).reshape(-1)
        rows = self._rows(tuple(names))
        present = rows >= 0
        P = np.zeros((len(rows), 3))
        vis = np.zeros(len(rows), dtype=bool)
        P[present] = pos[rows[present]]
        vis[present] = ~occ[rows[present]]
        vis &= np.all(np.isfinite(P), axis=1)
        # base markers: the last three labels of the marker set
        nb = len(self.marker_set.base_names)
        base_rows = slice(len(rows) - nb, len(rows))
        self.world.update(P[base_rows] if vis[base_rows].all() else None)
        if not self.world.ready:
            c.withheld += 1
            return BridgeOutput(stamp, None, None, None, "world frame not latched yet")
        fits = []
        row = 0
        for tpl in self.marker_set.tips:
            k = len(tpl.names)
            fits.append(fit_tip(tpl.points, P[row:row + k], vis[row:row + k],
                                self.params.fit_residual_bound))
            row += k
        return self._estimate(fits, stamp)

    def process_poses(self, base: np.ndarray | None, tips: list[np.ndarray | None],
                      stamp: float) -> BridgeOutput:
        """One frame of rigid-body poses (4, 4) in the capture frame: the base plate's (its
        frame is the world frame) and one per marked tip in marker-set order (its frame is the
        body's tip frame); None or non-finite = not tracked in this frame."""
        c = self.counters
        c.frames += 1
        if len(tips) != len(self.tips):
            raise ValueError(f"expected {len(self.tips)} tip poses "
                             f"({', '.join(st.body for st in self.tips)}), got {len(tips)}")
        if base is not None and np.all(np.isfinite(base)):
            # the plate's markers where the pose puts them: the world-frame estimator averages,
            # latches and detects moves exactly as it does for measured markers
            pts = self.marker_set.base_points
            self.world.update(pts @ base[:3, :3].T + base[:3, 3])
        if not self.world.ready:
            c.withheld += 1
            return BridgeOutput(stamp, None, None, None, "world frame not latched yet")
        fits = [TipFit("ok", 1, None, np.asarray(g, dtype=float))
                if g is not None and np.all(np.isfinite(g)) else TipFit("too_few", 0, None, None)
                for g in tips]
        return self._estimate(fits, stamp)

    def _estimate(self, fits: list[TipFit], stamp: float) -> BridgeOutput:
        """Tip poses from this frame's fits (a failed one holds its last pose), then the
        midpoint estimate."""
        c = self.counters
        T_wv = self.world.T_wv
        for fit, st in zip(fits, self.tips, strict=True):
            st.last_fit = fit
            if fit.ok:
                st.g_world = T_wv @ fit.g
                st.last_good_stamp = stamp
                st.fits += 1
            elif fit.status == "rejected":
                st.rejected += 1
            else:
                st.too_few += 1
            st.age = float("inf") if st.last_good_stamp is None else stamp - st.last_good_stamp
            st.stale = not fit.ok
        if any(st.g_world is None for st in self.tips):
            c.withheld += 1
            return BridgeOutput(stamp, None, None, None, "a tip has not been seen yet")
        poses = [st.g_world.copy() for st in self.tips]
        too_old = [st.body for st in self.tips if st.age > self.params.stale_timeout]
        if too_old:
            c.withheld += 1
            return BridgeOutput(stamp, poses, None, None,
                                f"tip {', '.join(too_old)} stale beyond stale_timeout")
        # a frame with a held (stale) tip, or the first after one or after a frame without an
        # estimate, breaks the sequence the chain estimator's filter runs on
        fresh = not any(st.stale for st in self.tips)
        restart = not (fresh and self._fresh_frame == c.frames - 1)
        est = self.estimator.estimate({st.body: st.g_world for st in self.tips}, stamp,
                                      restart=restart)
        if fresh:
            self._fresh_frame = c.frames
        c.cost.append(est.seconds)
        self.last_estimate = est
        if not est.converged:
            c.fallbacks += 1
            if self.params.model_fallback == "withhold":
                c.withheld += 1
                return BridgeOutput(stamp, poses, None, est,
                                    "model solve failed: midpoint withheld")
        if not np.all(np.isfinite(est.point)):
            c.withheld += 1
            return BridgeOutput(stamp, poses, None, est, "estimate not finite")
        c.midpoints += 1
        return BridgeOutput(stamp, poses, est.point.copy(), est, chain_state=est.chain_state)
