"""ccr_sim_node's true shape on /ccr/shape: at about shape_rate in realtime, absent in lockstep
unless asked for, and equal to the model's shape of the plant state it goes with."""

from __future__ import annotations

import time

import numpy as np
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from ccr_common import topics
from ccr_common.shape_markers import shape_of
from ccr_common.stamps import to_seconds
from ccr_model.backbone import chain_shape
from ccr_model.state import ChainState
from ccr_msgs.msg import PlantState


def test_shape_comes_at_the_set_rate_in_realtime_and_is_the_plant_state(
        start_sim, ros_peer, chain) -> None:
    ros_peer.record(MarkerArray, topics.SHAPE, key="shape")
    ros_peer.record(PlantState, topics.PLANT_STATE, key="state")
    ros_peer.record(Clock, topics.CLOCK, key="clock")
    # dt = 2 ms keeps the CPU use low; plant states at 20 Hz share the shape's 0.05 s grid
    proc = start_sim("realtime_shape", timing_mode="realtime", dt=2e-3, clock_rate=100.0,
                     plant_state_rate=20.0, marker_rate=25.0, shape_rate=5.0)
    assert "shape_rate=5 Hz" in proc.output()

    def sim_time() -> float:
        return max((to_seconds(m.clock) for m in ros_peer.got("clock")), default=-1.0)

    ros_peer.wait_for(lambda: sim_time() > 0.3, 60, "/clock past 0.3 s")
    t0 = sim_time()
    ros_peer.wait_for(lambda: sim_time() > t0 + 3.0, 30, "3 s of sim time")
    t1 = sim_time()
    stamps = [to_seconds(m.markers[0].header.stamp) for m in ros_peer.got("shape")]
    inside = [s for s in stamps if t0 <= s < t1]
    # 5 Hz of sim time over 3 s: 15 messages, one either way at the window's ends
    assert 14 <= len(inside) <= 16, (len(inside), t0, t1)
    gaps = np.diff(sorted(stamps))
    np.testing.assert_allclose(gaps, 0.2, atol=2.5e-3)  # on the 2 ms step grid
    # the shape is the model's at the plant state of the same stamp
    states = {round(to_seconds(m.header.stamp), 6): m for m in ros_peer.got("state")}
    checked = 0
    for msg in ros_peer.got("shape"):
        st = states.get(round(to_seconds(msg.markers[0].header.stamp), 6))
        if st is None:
            continue
        want = chain_shape(chain, ChainState(chain, np.array(st.q)))
        got = shape_of(msg)
        for g, w in zip(got.bodies, want.bodies, strict=True):
            np.testing.assert_allclose(g.points, w.points, rtol=0, atol=1e-12)
            np.testing.assert_allclose(g.tip, w.tip, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.task_point, [st.midpoint.x, st.midpoint.y,
                                                    st.midpoint.z], rtol=0, atol=1e-12)
        checked += 1
    assert checked >= 3


def test_lockstep_publishes_no_shape_by_default(start_sim, ros_peer) -> None:
    proc = start_sim("lockstep_shape", timing_mode="lockstep", dt=1e-3, control_period=0.01)
    assert "shape_rate=0 Hz" in proc.output()
    # discovery: once the node's plant-state publisher is seen, its others would be too
    ros_peer.wait_for(lambda: ros_peer.node.count_publishers(topics.PLANT_STATE) == 1, 30,
                      "the sim's publishers")
    time.sleep(0.5)
    assert ros_peer.node.count_publishers(topics.SHAPE) == 0
