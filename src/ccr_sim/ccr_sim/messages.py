"""The simulator's outputs as ROS messages (the one place that writes them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Point, PointStamped

from ccr_common import stamps
from ccr_common.fields import float_array
from ccr_msgs.msg import CommandApplied, MarkerArray, PlantState

from .markers import MarkerFrame
from .simulation import PlantSnapshot

WORLD_FRAME = "world"
VICON_FRAME = "vicon"


def plant_state_msg(snap: PlantSnapshot) -> PlantState:
    """The plant state, stamped with the snapshot's stamp (on the stamp clock)."""
    msg = PlantState()
    stamps.set_ns(msg.header.stamp, snap.stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.q = float_array(snap.q)
    msg.qdot = float_array(snap.qd)
    x, y, z = snap.midpoint.tolist()
    msg.midpoint = Point(x=x, y=y, z=z)
    msg.constraint_error = snap.constraint_error
    msg.kinetic_energy = float(snap.kinetic_energy)
    msg.potential_energy = float(snap.potential_energy)
    msg.tension = float_array(snap.tension)
    return msg


def midpoint_msg(midpoint: np.ndarray, stamp_ns: int) -> PointStamped:
    msg = PointStamped()
    stamps.set_ns(msg.header.stamp, stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    x, y, z = midpoint.tolist()
    msg.point = Point(x=x, y=y, z=z)
    return msg


def marker_msg(frame: MarkerFrame, stamp_ns: int) -> MarkerArray:
    msg = MarkerArray()
    stamps.set_ns(msg.header.stamp, stamp_ns)
    msg.header.frame_id = VICON_FRAME
    msg.names = list(frame.names)
    msg.positions = [Point(x=a, y=b, z=c) for a, b, c in frame.positions.tolist()]
    msg.occluded = frame.occluded.tolist()
    msg.frame_number = frame.frame_number
    return msg


def command_applied_msg(stamp: stamps.StampLike, applied_ns: int, names: Sequence[str],
                        displacement: np.ndarray, applier: str) -> CommandApplied:
    """A command as it took effect: its own stamp copied field by field (never through float
    seconds), when it took effect on the stamp clock, the displacements held (the goals)."""
    msg = CommandApplied()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp.sec), int(stamp.nanosec)
    msg.header.frame_id = applier
    stamps.set_ns(msg.applied, applied_ns)
    msg.names = list(names)
    msg.displacement = float_array(displacement)
    return msg
