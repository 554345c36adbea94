"""A chain's shape (ccr_model.backbone.ChainShape) as a visualization_msgs/MarkerArray and back.

The one conversion both shape publishers (ccr_sim: the true shape; the bridge: the estimated
one) and the bag analysis use. Layout of the array, one marker per item, ``ns`` naming it:

- ``backbone/<body>``: LINE_STRIP of the body's backbone curve (m, ``frame_id``);
- ``base/<body>``, ``tip/<body>``: SPHERE at the body's base and tip, with the full pose
  (orientation included, so the poses survive the round trip);
- ``midpoint``: SPHERE at the task point (the rod midpoint).

Ids count from 0 in array order. Every marker has lifetime 0 (kept until replaced), and
``frame_locked`` false. ``style`` picks the colours: ``true`` (opaque) or ``estimate``
(translucent, lighter), so both shapes can be shown in one view.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ccr_model.backbone import BodyCurve, ChainShape

from .poses import matrix_of, pose_msg

BACKBONE, BASE, TIP, MIDPOINT = "backbone", "base", "tip", "midpoint"
STYLES = ("true", "estimate")

#: m: drawn width of a backbone (about the rig's tube diameter) and diameter of the end spheres
LINE_WIDTH = 0.004
END_DIAMETER = 0.008
MIDPOINT_DIAMETER = 0.012

# one colour per body (cycled), a fixed one for the ends and the midpoint
_BODY_RGB = ((0.12, 0.47, 0.71), (0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (0.58, 0.40, 0.74))
_END_RGB = (0.3, 0.3, 0.3)
_MIDPOINT_RGB = (1.0, 0.5, 0.05)


def _colour(rgb: Sequence[float], style: str) -> ColorRGBA:
    if style == "true":
        return ColorRGBA(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=1.0)
    lighter = [0.5 + 0.5 * float(c) for c in rgb]
    return ColorRGBA(r=lighter[0], g=lighter[1], b=lighter[2], a=0.6)


def _sphere(ns: str, g: np.ndarray, diameter: float, colour: ColorRGBA) -> Marker:
    m = Marker(ns=ns, type=Marker.SPHERE, action=Marker.ADD, color=colour)
    m.pose = pose_msg(g)
    m.scale.x = m.scale.y = m.scale.z = float(diameter)
    return m


def shape_markers(shape: ChainShape, stamp, frame_id: str, style: str = "true") -> MarkerArray:
    """The shape as a MarkerArray stamped ``stamp`` (builtin_interfaces/Time) in ``frame_id``."""
    if style not in STYLES:
        raise ValueError(f"style: expected one of {STYLES}, got {style!r}")
    markers: list[Marker] = []
    for i, body in enumerate(shape.bodies):
        rgb = _BODY_RGB[i % len(_BODY_RGB)]
        line = Marker(ns=f"{BACKBONE}/{body.name}", type=Marker.LINE_STRIP, action=Marker.ADD,
                      color=_colour(rgb, style))
        line.pose.orientation.w = 1.0
        line.scale.x = LINE_WIDTH
        line.points = [Point(x=a, y=b, z=c) for a, b, c in np.asarray(body.points).tolist()]
        markers.append(line)
    for i, body in enumerate(shape.bodies):
        markers.append(_sphere(f"{BASE}/{body.name}", body.base, END_DIAMETER,
                               _colour(_END_RGB, style)))
        markers.append(_sphere(f"{TIP}/{body.name}", body.tip, END_DIAMETER,
                               _colour(_BODY_RGB[i % len(_BODY_RGB)], style)))
    mid = np.eye(4)
    mid[:3, 3] = shape.task_point
    markers.append(_sphere(MIDPOINT, mid, MIDPOINT_DIAMETER, _colour(_MIDPOINT_RGB, style)))
    for k, m in enumerate(markers):
        m.id = k
        m.header.stamp = stamp
        m.header.frame_id = frame_id
    return MarkerArray(markers=markers)


class ShapeMessageError(ValueError):
    """A MarkerArray that is not a shape of this layout; the message says what is missing."""


def shape_of(msg) -> ChainShape:
    """The ChainShape of a shape MarkerArray (an rclpy message or a bag's decoded namespace)."""
    points: dict[str, np.ndarray] = {}
    bases: dict[str, np.ndarray] = {}
    tips: dict[str, np.ndarray] = {}
    midpoint = None
    order: list[str] = []
    for m in msg.markers:
        kind, _, name = str(m.ns).partition("/")
        if kind == BACKBONE:
            points[name] = np.array([[p.x, p.y, p.z] for p in m.points], dtype=float)
            order.append(name)
        elif kind == BASE:
            bases[name] = matrix_of(m.pose)
        elif kind == TIP:
            tips[name] = matrix_of(m.pose)
        elif kind == MIDPOINT:
            p = m.pose.position
            midpoint = np.array([p.x, p.y, p.z], dtype=float)
    missing = [n for n in order if n not in bases or n not in tips]
    if not order or midpoint is None or missing:
        raise ShapeMessageError(
            "not a chain shape: expected backbone/<body>, base/<body> and tip/<body> markers "
            f"for every body and a midpoint marker (bodies {order}, without ends: {missing}, "
            f"midpoint {'found' if midpoint is not None else 'missing'})")
    bodies = tuple(BodyCurve(n, points[n], bases[n], tips[n]) for n in order)
    return ChainShape(bodies, midpoint)
