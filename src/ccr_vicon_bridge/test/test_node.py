"""The bridge and source nodes in their own processes, driven over topics by a peer in the test.

Every wait is bounded and waits for the topic it reads (there is no ordering across topics);
nothing asserts on wall-clock timing.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PointStamped, PoseArray

from ccr_common import topics
from ccr_common.stamps import set_ns
from ccr_model import se3
from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_msgs.msg import MarkerArray, PlantState, TendonCommand
from ros_helpers import node_command, params_file

#: the first node start in a fresh environment compiles the model's numba kernels
NODE_READY_TIMEOUT = 120.0
T_VW = se3.pose(np.array([0.4, -0.2, 1.1]), se3.rpy_to_rotation(np.array([0.05, -0.1, 0.8])))


def ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def start_bridge(spawn, tmp_path, name="bridge", **params):
    cfg = params_file(tmp_path / f"{name}.yaml", params)
    proc = spawn([*node_command("ccr_vicon_bridge_node", "ccr_vicon_bridge.node"), "--ros-args",
                  "--params-file", str(cfg)], name=f"ccr_vicon_bridge_node-{name}")
    proc.wait_for_output(r"\]: ready: ", timeout=NODE_READY_TIMEOUT)
    return proc


def marker_msg(ms, positions, occluded, stamp_ns: int, number: int) -> MarkerArray:
    msg = MarkerArray()
    set_ns(msg.header.stamp, stamp_ns)
    msg.header.frame_id = "vicon"
    msg.names = list(ms.names)
    pos = np.where(occluded[:, None], 0.0, positions)
    msg.positions = [Point(x=a, y=b, z=c) for a, b, c in pos.tolist()]
    msg.occluded = [bool(o) for o in occluded]
    msg.frame_number = number
    return msg


def rotation_of(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_bad_parameter_files_are_refused_naming_the_parameter(spawn, tmp_path) -> None:
    cases = [
        (["ccr_vicon_bridge_node", "ccr_vicon_bridge.node"], {"estimator": "spline"},
         "parameter 'estimator': expected one of ['model', 'chain', 'chord']"),
        (["ccr_vicon_bridge_node", "ccr_vicon_bridge.node"],
         {"marker_set_file": str(tmp_path / "none.yaml")}, "none.yaml: cannot read"),
        (["ccr_vicon_source_node", "ccr_vicon_bridge.source_node"], {"backend": "csv"},
         "parameter 'csv_file': expected a capture file"),
        (["ccr_vicon_source_node", "ccr_vicon_bridge.source_node"], {"backend": "datastream"},
         "needs the optional Python package 'pyvicon-datastream'"),
    ]
    procs = []
    for i, (exe, params, _) in enumerate(cases):
        cfg = params_file(tmp_path / f"bad{i}.yaml", params)
        procs.append(spawn([*node_command(*exe), "--ros-args", "--params-file", str(cfg)],
                           name=f"bad-{i}"))
    for proc, (_, _, expected) in zip(procs, cases, strict=True):
        assert proc.wait(timeout=90) == 2, proc.output()[-2000:]
        assert expected in proc.output()
        assert "Traceback" not in proc.output()


def test_bridge_publishes_true_poses_and_midpoint_then_goes_stale(
        spawn, tmp_path, peer, marker_set, tensioned, markers_of) -> None:
    """Scripted noise-free frames of a known configuration: the midpoint (default estimator) and
    both tip poses come back in the world frame, stamped with the frames' stamps; with 2 of
    arm 2's 4 markers occluded the midpoint stops after stale_timeout of stamp time while the
    tip poses (arm 2 held) go on, and /diagnostics says arm 2 is stale."""
    mid_key = peer.record(PointStamped, topics.MIDPOINT)
    tip_key = peer.record(PoseArray, topics.TIP_POSES)
    diag_key = peer.record(DiagnosticArray, topics.DIAGNOSTICS)
    pub = peer.publisher(MarkerArray, topics.MARKERS)
    start_bridge(spawn, tmp_path, base_frame_frames=3, stale_timeout=0.1,
                 diagnostics_period=0.2)
    ms = marker_set
    pos = markers_of(ms, tensioned.tips, T_VW)
    visible = np.zeros(len(ms.names), bool)
    period = 20_000_000  # 20 ms of stamp time per frame
    k = 0

    def send(occluded) -> None:
        nonlocal k
        k += 1
        pub.publish(marker_msg(ms, pos, occluded, k * period, k))
        time.sleep(0.02)

    deadline = time.monotonic() + 60
    while len(peer.got(mid_key)) < 5:
        assert time.monotonic() < deadline, "no midpoint from the bridge within 60 s"
        send(visible)
    mids = peer.got(mid_key)
    for m in mids:
        assert m.header.frame_id == "world" and ns(m) % period == 0 and ns(m) <= k * period
        x = np.array([m.point.x, m.point.y, m.point.z])
        assert np.linalg.norm(x - tensioned.midpoint) < 1e-6
    peer.wait_for(lambda: len(peer.got(tip_key)) >= 3, 10, "tip poses")
    arr = peer.got(tip_key)[-1]
    assert arr.header.frame_id == "world" and len(arr.poses) == 2
    for pose, body in zip(arr.poses, ("arm1", "arm2"), strict=True):
        g = tensioned.tips[body]
        p = pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], g[:3, 3], atol=1e-9)
        np.testing.assert_allclose(rotation_of(pose.orientation), g[:3, :3], atol=1e-9)

    occluded = visible.copy()
    occluded[[ms.names.index("arm2_tip_1"), ms.names.index("arm2_tip_3")]] = True
    k_stale = k
    for _ in range(15):  # 0.3 s of stamp time, three times stale_timeout
        send(occluded)
    last = k * period
    peer.wait_for(lambda: any(ns(a) == last for a in peer.got(tip_key)), 20,
                  "the tip poses of the last occluded frame")
    late = [m for m in peer.got(mid_key) if ns(m) > (k_stale * period + 110_000_000)]
    assert not late, f"midpoints after the stale timeout: {[ns(m) for m in late]}"
    held = [a for a in peer.got(tip_key) if ns(a) == last][0].poses[1].position
    np.testing.assert_allclose([held.x, held.y, held.z], tensioned.tips["arm2"][:3, 3],
                               atol=1e-9)

    def arm2_stale() -> bool:
        for d in peer.got(diag_key):
            for st in d.status:
                if st.name.endswith("tip arm2"):
                    kv = {v.key: v.value for v in st.values}
                    if kv.get("stale") == "True" and kv.get("visible_markers") == "2":
                        return True
        return False

    peer.wait_for(arm2_stale, 20, "diagnostics saying arm2 is stale with 2 markers")
    # markers back: the midpoint comes back
    n_before = len(peer.got(mid_key))
    deadline = time.monotonic() + 20
    while len(peer.got(mid_key)) <= n_before:
        assert time.monotonic() < deadline, "midpoint did not resume"
        send(visible)


@pytest.mark.parametrize("estimator", ["model", "chain"])
def test_simulated_rig_end_to_end(spawn, tmp_path, peer, estimator) -> None:
    """ccr_sim_node (realtime, markers on, 0.5 mm noise, 1 % dropout, a rotated and shifted
    Vicon frame, publish_midpoint false) + ccr_vicon_bridge_node: the bridge's midpoint against
    the plant's true midpoint at the same stamps, while a constant tension makes the rig move.
    With the chain estimator, /ccr/chain_estimate's q and qdot against the plant's too.

    dt = 1 ms so that the 25 Hz marker instants fall on the 100 Hz plant-state instants (equal
    stamps). The true plant has 0.7 x nominal inertia; neither estimate depends on the rod's
    weight with the rig's basis (test_midpoint; the chain fit is kinematic), so no inertia
    parameter is needed."""
    mid_key = peer.record(PointStamped, topics.MIDPOINT)
    state_key = peer.record(PlantState, topics.PLANT_STATE, depth=500)
    chain_key = peer.record(PlantState, topics.CHAIN_ESTIMATE, depth=500)
    sim_cfg = params_file(tmp_path / "sim.yaml", dict(
        timing_mode="realtime", dt=1e-3, marker_rate=25.0, plant_state_rate=100.0,
        marker_noise_mm=0.5, publish_midpoint=False, seed=3,
        world_to_vicon=[0.4, -0.2, 1.1, 0.05, -0.1, 0.8]))
    sim = spawn([*node_command("ccr_sim_node", "ccr_sim.node"), "--ros-args", "--params-file",
                 str(sim_cfg)], name="ccr_sim_node-e2e")
    start_bridge(spawn, tmp_path, name=f"e2e-{estimator}", estimator=estimator)
    sim.wait_for_output(r"\]: ready: ", timeout=NODE_READY_TIMEOUT)
    cmd_pub = peer.publisher(TendonCommand, topics.TENDON_COMMAND)

    def pairs() -> list[tuple[np.ndarray, np.ndarray]]:
        truth = {ns(s): np.array([s.midpoint.x, s.midpoint.y, s.midpoint.z])
                 for s in peer.got(state_key)}
        out = []
        for m in peer.got(mid_key):
            t = truth.get(ns(m))
            if t is not None:
                out.append((np.array([m.point.x, m.point.y, m.point.z]), t))
        return out

    deadline = time.monotonic() + 120
    while len(pairs()) < 100:
        assert time.monotonic() < deadline, (f"only {len(pairs())} matched midpoints; bridge "
                                             f"midpoints {len(peer.got(mid_key))}")
        cmd = TendonCommand()
        cmd.tension = [8.0, 6.0, -6.0]
        cmd_pub.publish(cmd)
        time.sleep(0.1)
    est, true = map(np.array, zip(*pairs(), strict=True))
    err = np.linalg.norm(est - true, axis=1)
    # the offset common to all frames (the world frame's residual error, refined frame by
    # frame) over the later half, after the bridge has averaged 60+ base-marker frames; the
    # mean of 50 frames of ~0.45 mm noise per axis still scatters by ~0.06 mm per axis
    bias = np.linalg.norm((est - true)[len(err) // 2:].mean(axis=0))
    travel = np.linalg.norm(true.max(axis=0) - true.min(axis=0))
    print(f"end to end ({estimator}): {len(err)} frames, error RMS "
          f"{1e3 * np.sqrt(np.mean(err ** 2)):.3f} mm, max {1e3 * err.max():.3f} mm, "
          f"bias {1e3 * bias:.3f} mm, travel {1e3 * travel:.1f} mm")
    assert travel > 2e-3  # the rig moved under the tension
    assert np.sqrt(np.mean(err ** 2)) < 1.2e-3
    assert bias < 0.6e-3
    assert np.all(np.isfinite(est))
    if estimator == "model":
        assert not peer.got(chain_key)  # published only by the chain estimator
        return
    check_chain_estimates(peer.got(chain_key), peer.got(state_key), peer.got(mid_key))


def check_chain_estimates(estimates, states, mids) -> None:
    """The published chain states at the plant's stamps: q on the manifold near the plant's,
    the task point the midpoint's; the midpoint velocity J qdot against the plant's after the
    filter's transient, printed. Under the constant tension the rig rings at its first mode
    (~3.5 Hz, sub-millimetre amplitude, below what 25 Hz frames with 0.5 mm noise resolve), so
    only a bound that catches a wrong scale is asserted here; test_core checks the velocity on a
    slow motion."""
    from ccr_model.config import default_system_path, load_system

    chain = load_system(default_system_path())
    truth = {ns(s): s for s in states}
    mid_at = {ns(m): np.array([m.point.x, m.point.y, m.point.z]) for m in mids}
    rows = []
    for m in estimates:
        s = truth.get(ns(m))
        if s is None:
            continue
        q, qd = np.array(m.q), np.array(m.qdot)
        assert q.shape == qd.shape == (chain.n,) and m.header.frame_id == "world"
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and len(m.tension) == 0
        assert m.constraint_error < 1e-9
        x_est = np.array([m.midpoint.x, m.midpoint.y, m.midpoint.z])
        if ns(m) in mid_at:
            np.testing.assert_allclose(x_est, mid_at[ns(m)], atol=1e-12)
        J_est = task(chain, ChainState(chain, q)).J
        J_true = task(chain, ChainState(chain, np.array(s.q))).J
        rows.append((ns(m), J_est @ qd, J_true @ np.array(s.qdot), np.abs(q - np.array(s.q))))
    assert len(rows) >= 80, f"only {len(rows)} chain estimates at plant-state stamps"
    rows.sort(key=lambda r: r[0])
    later = rows[25:]  # after the filter's transient (1 s at 25 Hz)
    v_err = np.array([np.linalg.norm(r[1] - r[2]) for r in later])
    v_true = np.array([np.linalg.norm(r[2]) for r in later])
    q_err = np.array([r[3].max() for r in later])
    print(f"chain estimate: {len(rows)} states; midpoint velocity error RMS "
          f"{1e3 * np.sqrt(np.mean(v_err ** 2)):.2f} mm/s (true speed RMS "
          f"{1e3 * np.sqrt(np.mean(v_true ** 2)):.2f} mm/s); q error max-norm median "
          f"{np.median(q_err):.3g}")
    assert np.sqrt(np.mean(v_err ** 2)) < 2.0 * np.sqrt(np.mean(v_true ** 2)) + 10e-3
    assert np.median(q_err) < 0.5


@pytest.mark.parametrize("loop", [False])
def test_csv_source_replays_a_capture_into_the_bridge(spawn, tmp_path, peer, marker_set,
                                                      rest, markers_of, loop) -> None:
    """CSV capture (mm) -> ccr_vicon_source_node -> ccr_vicon_bridge_node -> the rest midpoint;
    the source ends with status 0 at the end of the file."""
    from ccr_vicon_bridge.sources import RawFrame, write_csv

    ms = marker_set
    pos_mm = 1e3 * markers_of(ms, rest.tips, T_VW)
    occ = np.zeros(len(ms.names), bool)
    write_csv(tmp_path / "cap.csv", [RawFrame(ms.names, pos_mm, occ, 100 + i)
                                     for i in range(150)])
    mid_key = peer.record(PointStamped, topics.MIDPOINT)
    start_bridge(spawn, tmp_path, name="csv")
    cfg = params_file(tmp_path / "src.yaml", dict(
        backend="csv", csv_file=str(tmp_path / "cap.csv"), rate=50.0, loop=loop,
        wait_for_subscribers=1))
    src = spawn([*node_command("ccr_vicon_source_node", "ccr_vicon_bridge.source_node"),
                 "--ros-args", "--params-file", str(cfg)], name="ccr_vicon_source_node-csv")
    peer.wait_for(lambda: len(peer.got(mid_key)) >= 5, 60, "midpoints from the replay")
    m = peer.got(mid_key)[-1]
    assert np.linalg.norm(np.array([m.point.x, m.point.y, m.point.z]) - rest.midpoint) < 1e-6
    assert src.wait(timeout=60) == 0
    assert "replay finished after 150 frames" in src.output()


def test_quaternion_of_round_trips_every_branch() -> None:
    from ccr_common.poses import quaternion_of

    rng = np.random.default_rng(9)
    rotations = [se3.rpy_to_rotation(rng.uniform(-3.2, 3.2, 3)) for _ in range(200)]
    rotations += [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                  np.diag([-1.0, -1.0, 1.0]), np.eye(3)]  # half turns: trace -1
    for R in rotations:
        q = quaternion_of(R)
        assert abs(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 - 1.0) < 1e-12
        np.testing.assert_allclose(rotation_of(q), R, atol=1e-12)
