"""ccr-analyze --shape-figure: the rig's shapes drawn from a bag's shape topic."""

from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Point, PointStamped, Vector3
from rclpy.serialization import serialize_message

from ccr_bringup.analyze_cli import main
from ccr_bringup.bag_writer import BagWriter
from ccr_bringup.run_record import RunRecordError
from ccr_bringup.shape_record import snapshots
from ccr_common import topics
from ccr_common.shape_markers import shape_markers
from ccr_common.stamps import set_ns
from ccr_model.backbone import chain_shape
from ccr_model.config import default_system_path, load_system
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_msgs.msg import ControllerState, TendonCommand

SHAPES = 9  # one per 0.1 s


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> tuple[Path, list[np.ndarray], list[np.ndarray]]:
    """A bag as a graph run records it: shapes at 10 Hz of the rig bent a little more each
    time, the reference and the controller's streams at 25 Hz."""
    chain = load_system(default_system_path())
    path = tmp_path_factory.mktemp("shapes") / "run.mcap"
    mids, tips = [], []
    q = None
    with BagWriter(path) as w:
        for k in range(SHAPES):
            q = solve_equilibrium(chain, tensions=np.array([1.5 * k, 0.0, 0.0]), q0=q).q
            shape = chain_shape(chain, ChainState(chain, q))
            mids.append(shape.task_point)
            tips.append(shape.bodies[0].tip)
            ns = 2_000_000_000 + 100_000_000 * k
            stamp = PointStamped().header.stamp
            set_ns(stamp, ns)
            w.write(topics.resolve(topics.SHAPE), "visualization_msgs/msg/MarkerArray",
                    serialize_message(shape_markers(shape, stamp, "world")), ns, ns)
            for j in range(4):
                t = ns + 25_000_000 * j
                ref = PointStamped()
                set_ns(ref.header.stamp, t)
                ref.point = Point(x=0.3, y=0.001 * k, z=0.35)
                st = ControllerState(mode="adaptive", error_norm=1e-3)
                set_ns(st.header.stamp, t)
                st.x, st.x_desired, st.error = Point(), ref.point, Vector3()
                cmd = TendonCommand(names=["u1", "u2", "u3"], tension=[1.5 * k, 0.0, 0.0],
                                    displacement=[0.0] * 3, saturated=[False] * 3)
                set_ns(cmd.header.stamp, t)
                for topic, type_name, msg in (
                        (topics.REFERENCE, "geometry_msgs/msg/PointStamped", ref),
                        (topics.CONTROLLER_STATE, "ccr_msgs/msg/ControllerState", st),
                        (topics.TENDON_COMMAND, "ccr_msgs/msg/TendonCommand", cmd)):
                    w.write(topics.resolve(topic), type_name, serialize_message(msg), t + 1,
                            t + 1)
    return path, mids, tips


def test_snapshots_spread_over_the_run_with_the_reference_then(bag) -> None:
    path, mids, tips = bag
    rec = snapshots(path, 3)
    assert [round(s.t, 3) for s in rec.snapshots] == [2.0, 2.4, 2.8]
    for s, k in zip(rec.snapshots, (0, 4, 8), strict=True):
        np.testing.assert_array_equal(s.shape.task_point, mids[k])
        np.testing.assert_allclose(s.shape.bodies[0].tip, tips[k], atol=1e-12)
        # the newest reference at or before the shape's stamp: the one of the same stamp
        np.testing.assert_allclose(s.reference, [0.3, 0.001 * k, 0.35])
    assert rec.midpoints.shape == (SHAPES, 3) and rec.references.shape == (4 * SHAPES, 3)
    assert len(snapshots(path, 50).snapshots) == SHAPES  # never more than recorded
    with pytest.raises(RunRecordError, match="no shapes on ccr/shape_estimate"):
        snapshots(path, 3, topics.SHAPE_ESTIMATE)


def test_ccr_analyze_writes_the_shape_figure(bag, tmp_path) -> None:
    path, _, _ = bag
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        assert main([str(path), "--shape-figure", str(tmp_path / "shapes.png"),
                     "--snapshots", "4"]) == 0
    png = (tmp_path / "shapes.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "(4 snapshots)" in err.getvalue()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        assert main([str(path), "--shape-figure", str(tmp_path / "x.png"),
                     "--shape-topic", topics.SHAPE_ESTIMATE]) == 2
    assert "no shapes on ccr/shape_estimate" in err.getvalue()
    assert not (tmp_path / "x.png").exists()
