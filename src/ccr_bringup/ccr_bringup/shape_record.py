"""The rig's shapes as a bag recorded them: the shape topics' MarkerArrays
(ccr_common.shape_markers) read back into ccr_model.backbone.ChainShape snapshots, with the
reference at their stamps."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccr_common import topics
from ccr_common.shape_markers import ShapeMessageError, shape_of
from ccr_common.stamps import to_seconds
from ccr_model.backbone import ChainShape

from .run_record import RunRecordError


@dataclass(frozen=True)
class ShapeSnapshot:
    """One shape at stamp t (s) and the reference x_d (3,) in force then (None: none recorded)."""

    t: float
    shape: ChainShape
    reference: np.ndarray | None


def read_shapes(path: str | Path, topic: str = topics.SHAPE
                ) -> tuple[list[tuple[float, ChainShape]], np.ndarray, np.ndarray]:
    """(stamped shapes on ``topic``, reference stamps (k,), reference points (k, 3)) of a bag."""
    from ccr_bringup.bag_format import BagError
    from ccr_bringup.bag_reader import BagReader

    shapes: list[tuple[float, ChainShape]] = []
    ref_t: list[float] = []
    ref_x: list[list[float]] = []
    try:
        for m in BagReader(path).messages([topic, topics.REFERENCE]):
            msg = m.message
            if m.topic == topic or topics.graph_name(m.topic) == topic:  # any namespace
                if not msg.markers:
                    continue
                try:
                    shapes.append((to_seconds(msg.markers[0].header.stamp), shape_of(msg)))
                except ShapeMessageError as exc:
                    raise RunRecordError(f"{path}: {topic}: {exc}") from None
            else:
                ref_t.append(to_seconds(msg.header.stamp))
                ref_x.append([msg.point.x, msg.point.y, msg.point.z])
    except BagError as exc:
        raise RunRecordError(str(exc)) from None
    if not shapes:
        raise RunRecordError(f"{path}: no shapes on {topic} (record a graph whose sim publishes "
                             "them: shape_rate > 0, and shape_in_lockstep in lockstep)")
    order = np.argsort(ref_t, kind="stable")
    return (shapes, np.asarray(ref_t, dtype=float)[order],
            np.asarray(ref_x, dtype=float).reshape(-1, 3)[order])


@dataclass(frozen=True)
class ShapeRecord:
    """A few snapshots of a recording's shapes, and the whole midpoint and reference paths
    ((k, 3) each, m, in stamp order) they come from."""

    snapshots: tuple[ShapeSnapshot, ...]
    midpoints: np.ndarray
    references: np.ndarray


def snapshots(path: str | Path, count: int, topic: str = topics.SHAPE) -> ShapeRecord:
    """``count`` shapes spread evenly over the recording (first and last included), each with
    the newest reference stamped at or before it."""
    if count < 1:
        raise ValueError(f"count: expected at least 1 snapshot, got {count}")
    shapes, ref_t, ref_x = read_shapes(path, topic)
    shapes.sort(key=lambda s: s[0])
    picks = np.unique(np.round(np.linspace(0, len(shapes) - 1, count)).astype(int))
    out = []
    for i in picks:
        t, shape = shapes[int(i)]
        k = int(np.searchsorted(ref_t, t + 1e-9, side="right")) - 1
        out.append(ShapeSnapshot(t, shape, ref_x[k].copy() if k >= 0 else None))
    return ShapeRecord(tuple(out), np.array([s.task_point for _, s in shapes]), ref_x)
