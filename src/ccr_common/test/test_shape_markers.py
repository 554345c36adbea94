"""The shape MarkerArray (ccr_common.shape_markers) survives rclpy's CDR serialization and reads
back as the same shape; a MarkerArray of another layout is refused with what is missing."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from ccr_common.shape_markers import ShapeMessageError, shape_markers, shape_of
from ccr_model.backbone import chain_shape
from ccr_model.config import default_system_path, load_system
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium


@pytest.fixture(scope="module")
def shape():
    chain = load_system(default_system_path())
    q = solve_equilibrium(chain, tensions=np.array([10.0, -8.0, 6.0])).q
    return chain_shape(chain, ChainState(chain, q))


@pytest.mark.parametrize("style", ["true", "estimate"])
def test_round_trip_through_serialization(shape, style) -> None:
    stamp = Time(sec=12, nanosec=345_000_000)
    msg = shape_markers(shape, stamp, "world", style=style)
    back = deserialize_message(serialize_message(msg), MarkerArray)
    assert [m.id for m in back.markers] == list(range(len(back.markers)))
    assert all(m.header.frame_id == "world" and m.header.stamp == stamp for m in back.markers)
    lines = [m for m in back.markers if m.type == Marker.LINE_STRIP]
    assert [m.ns for m in lines] == [f"backbone/{b.name}" for b in shape.bodies]
    read = shape_of(back)
    assert [b.name for b in read.bodies] == [b.name for b in shape.bodies]
    for got, want in zip(read.bodies, shape.bodies, strict=True):
        np.testing.assert_array_equal(got.points, want.points)
        np.testing.assert_allclose(got.base, want.base, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.tip, want.tip, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(read.task_point, shape.task_point)


def test_an_unknown_style_and_a_foreign_array_are_refused(shape) -> None:
    with pytest.raises(ValueError, match="style: expected one of"):
        shape_markers(shape, Time(), "world", style="pink")
    msg = shape_markers(shape, Time(), "world")
    msg.markers = [m for m in msg.markers if not m.ns.startswith("tip/")]
    with pytest.raises(ShapeMessageError, match="without ends"):
        shape_of(msg)
    with pytest.raises(ShapeMessageError, match="midpoint missing"):
        shape_of(MarkerArray(markers=[m for m in shape_markers(shape, Time(), "w").markers
                                      if m.ns != "midpoint"]))
