"""Rigid-body capture through the ``motioncapture`` wheel: its ``mock`` system as the server.

The mock streams fixed rigid bodies given as ``name(x,y,z,qw,qx,qy,qz)`` (metres, single
precision). Here they are the rig's rest pose seen from a rotated, shifted capture frame: the
base plate's subject at the world frame, each tip's subject at that body's tip frame.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseArray
from visualization_msgs.msg import MarkerArray as ShapeMarkers

from ccr_common import topics
from ccr_common.shape_markers import shape_of
from ccr_model import se3
from ccr_vicon_bridge.core import BridgeCore
from ccr_vicon_bridge.params import BridgeParams
from ccr_vicon_bridge.source_params import validate
from ccr_vicon_bridge.sources import MotionCaptureSource, SourceError
from ros_helpers import node_command, params_file

NODE_READY_TIMEOUT = 120.0

T_CW = se3.pose(np.array([0.4, -0.25, 0.05]), se3.rpy_to_rotation(np.array([0.1, -0.2, 0.7])))
SUBJECTS = ["base_plate", "arm1_tip", "arm2_tip"]


def start_bridge(spawn, tmp_path, name: str, **params):
    proc = spawn([*node_command("ccr_vicon_bridge_node", "ccr_vicon_bridge.node"), "--ros-args",
                  "--params-file", str(params_file(tmp_path / f"{name}.yaml", params))],
                 name=f"ccr_vicon_bridge_node-{name}")
    proc.wait_for_output(r"\]: ready: ", timeout=NODE_READY_TIMEOUT)
    return proc


def quaternion_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    from ccr_common.poses import quaternion_of
    q = quaternion_of(R)
    return q.w, q.x, q.y, q.z


def mock_bodies(tips: dict[str, np.ndarray], drop: str = "") -> str:
    """The mock's rigid_bodies setting of the rig's subjects (``drop``: one left out)."""
    poses = {"base_plate": T_CW, "arm1_tip": T_CW @ tips["arm1"], "arm2_tip": T_CW @ tips["arm2"]}
    items = []
    for name, g in poses.items():
        if name == drop:
            continue
        numbers = [*g[:3, 3], *quaternion_wxyz(g[:3, :3])]
        items.append(f"{name}({','.join(f'{v:.9g}' for v in numbers)})")
    return ";".join(items)


def test_the_mock_yields_every_subject_and_nan_for_an_untracked_one(rest) -> None:
    src = MotionCaptureSource("mock", "", SUBJECTS,
                              {"rigid_bodies": mock_bodies(rest.tips, drop="arm2_tip")})
    src.connect()
    try:
        deadline = time.monotonic() + 10.0
        frame = None
        while frame is None and time.monotonic() < deadline:
            frame = src.next_frame()
            time.sleep(0.02)
        assert frame is not None and src.connected
        assert frame.names == tuple(SUBJECTS)
        np.testing.assert_allclose(frame.poses[0], T_CW, atol=1e-6)
        np.testing.assert_allclose(frame.poses[1], T_CW @ rest.tips["arm1"], atol=1e-6)
        assert np.all(np.isnan(frame.poses[2]))
    finally:
        src.close()


def test_a_failed_connect_is_retried_with_backoff(rest) -> None:
    """The first two connects fail (a server not up yet); the third reaches the mock."""
    import motioncapture

    calls: list[float] = []

    def connect(kind: str, cfg: dict[str, str]):
        calls.append(time.monotonic())
        if len(calls) <= 2:
            raise RuntimeError("connection refused")
        return motioncapture.connect(kind, cfg)

    src = MotionCaptureSource("mock", "", SUBJECTS, {"rigid_bodies": mock_bodies(rest.tips)},
                              connect_fn=connect, backoff_initial=0.1, backoff_max=1.0)
    src.connect()
    try:
        deadline = time.monotonic() + 10.0
        while src.next_frame() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert src.connected and src.connects == 1 and src.failures == 2
        assert "connection refused" in src.last_error
        gaps = np.diff(calls)
        assert 0.09 < gaps[0] < 0.5 and 0.19 < gaps[1] < 0.8  # 0.1 s, then doubled
    finally:
        src.close()


def test_a_bad_type_and_missing_subjects_are_refused() -> None:
    with pytest.raises(SourceError, match="mocap_type: expected one of"):
        MotionCaptureSource("kinect", "", SUBJECTS)
    from ccr_common.params import ParameterError
    with pytest.raises(ParameterError, match="subjects"):
        validate({"backend": "motioncapture"})
    with pytest.raises(ParameterError, match="mocap_options"):
        validate({"backend": "motioncapture", "subjects": SUBJECTS, "mocap_options": ["x"]})


def test_the_core_takes_subject_poses(rest, tensioned) -> None:
    core = BridgeCore(BridgeParams.from_mapping({"input": "subject_poses"}))
    tips = [T_CW @ rest.tips["arm1"], T_CW @ rest.tips["arm2"]]
    out = None
    for k in range(12):  # the world frame latches after base_frame_frames (10) frames
        out = core.process_poses(T_CW, tips, 0.04 * k)
    assert out.midpoint is not None, out.reason
    np.testing.assert_allclose(out.midpoint, rest.midpoint, atol=1e-7)
    np.testing.assert_allclose(out.tip_poses[0], rest.tips["arm1"], atol=1e-9)
    # an untracked tip holds its last pose, then goes stale
    out = core.process_poses(T_CW, [tips[0], None], 0.48)
    assert out.midpoint is not None and core.tips[1].stale
    out = core.process_poses(T_CW, [tips[0], np.full((4, 4), np.nan)], 0.80)
    assert out.midpoint is None and "stale beyond stale_timeout" in out.reason
    with pytest.raises(ValueError, match="expected 2 tip poses"):
        core.process_poses(T_CW, tips[:1], 0.9)


def test_mock_capture_source_to_bridge_to_midpoint(spawn, tmp_path, peer, rest, chain) -> None:
    """ccr_vicon_source_node (backend motioncapture, mock system) -> ccr_vicon_bridge_node
    (input subject_poses) -> the rest midpoint on /ccr/midpoint and the estimated shape."""
    poses_key = peer.record(PoseArray, topics.SUBJECT_POSES, reliable=False)
    mid_key = peer.record(PointStamped, topics.MIDPOINT, reliable=False)
    shape_key = peer.record(ShapeMarkers, topics.SHAPE_ESTIMATE)
    diag_key = peer.record(DiagnosticArray, topics.DIAGNOSTICS)
    start_bridge(spawn, tmp_path, name="mocap", input="subject_poses")
    cfg = params_file(tmp_path / "src.yaml", dict(
        backend="motioncapture", mocap_type="mock", host="", subjects=SUBJECTS, rate=100.0,
        mocap_options=[f"rigid_bodies={mock_bodies(rest.tips)}", "frequency=50"]))
    src = spawn([*node_command("ccr_vicon_source_node", "ccr_vicon_bridge.source_node"),
                 "--ros-args", "--params-file", str(cfg)], name="ccr_vicon_source_node-mocap")
    peer.wait_for(lambda: len(peer.got(mid_key)) >= 10, 60, "midpoints from the mock capture")
    # the test's own subscription to the source is matched on its own schedule
    peer.wait_for(lambda: len(peer.got(poses_key)) >= 1, 30, "the source's pose arrays")
    arr = peer.got(poses_key)[-1]
    assert arr.header.frame_id == "vicon" and len(arr.poses) == 3
    for m in peer.got(mid_key)[-5:]:
        assert m.header.frame_id == "world"
        err = np.linalg.norm(np.array([m.point.x, m.point.y, m.point.z]) - rest.midpoint)
        assert err < 1e-5, err  # the mock's single precision: about 1e-7 m per coordinate
    peer.wait_for(lambda: len(peer.got(shape_key)) >= 2, 30, "estimated shapes")
    peer.wait_for(lambda: any(st.name.startswith("/ccr_vicon_source") for m in peer.got(diag_key)
                              for st in m.status), 30, "the source's diagnostics")
    shape = shape_of(peer.got(shape_key)[-1])
    assert [b.name for b in shape.bodies] == [b.name for b in chain.bodies]
    np.testing.assert_allclose(shape.bodies[0].tip, rest.tips["arm1"], atol=1e-4)
    assert src.returncode is None  # a live source keeps streaming
    diag = {kv.key: kv.value for m in peer.got(diag_key) for st in m.status
            if st.name.startswith("/ccr_vicon_source") for kv in st.values}
    assert diag["mocap_type"] == "mock" and int(diag["frames_received"]) > 0
    assert diag["connects"] == "1" and diag["failures"] == "0"

