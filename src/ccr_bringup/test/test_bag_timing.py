"""A graph run's timing from its bag (bag_timing.py): /clock against publish times, updates per
midpoint, on bags written through BagWriter and read back through the real MCAP reader."""

from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from ccr_bringup.bag_timing import run_timing
from ccr_bringup.bag_writer import BagWriter
from ccr_common.stamps import set_ns

WALL0 = 1_700_000_000_000_000_000  # ns, the publishers' wall clock at the bag's start


def _write(path: Path, rtf: float, seconds: float, answered_every: int,
           namespace: str = "", lag_wall_ns: int = 190, system_stamps: bool = False) -> None:
    """A bag of a graph whose sim time runs at rtf x the wall clock: /clock at 100 Hz, midpoints
    at 25 Hz, a controller update for all but every answered_every-th midpoint, published
    lag_wall_ns of wall time after the midpoint's instant; stamped with sim time, or with
    ``system_stamps`` the wall time of that instant (the sim's stamp_clock: system)."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock

    from ccr_msgs.msg import ControllerState

    with BagWriter(path) as w:
        for k in range(round(seconds * 100) + 1):
            sim_ns = 10_000_000 * k
            wall = WALL0 + round(sim_ns / rtf)
            c = Clock()
            set_ns(c.clock, sim_ns)
            w.write("/clock", "rosgraph_msgs/msg/Clock", serialize_message(c), wall + 50, wall)
            if k % 4:
                continue
            stamp_ns = wall if system_stamps else sim_ns
            m = PointStamped()
            set_ns(m.header.stamp, stamp_ns)
            w.write(f"{namespace}/ccr/midpoint", "geometry_msgs/msg/PointStamped",
                    serialize_message(m), wall + 100, wall + 90)
            if answered_every and (k // 4) % answered_every == answered_every - 1:
                continue
            s = ControllerState()
            set_ns(s.header.stamp, stamp_ns)
            w.write(f"{namespace}/ccr/controller_state", "ccr_msgs/msg/ControllerState",
                    serialize_message(s), wall + lag_wall_ns + 10, wall + lag_wall_ns)


@pytest.mark.parametrize("rtf", [1.0, 0.25])
def test_the_real_time_factor_is_sim_time_over_publish_time(tmp_path: Path, rtf: float) -> None:
    bag = tmp_path / "run.mcap"
    _write(bag, rtf, 4.0, answered_every=0)
    timing = run_timing(bag, 1.0, 3.0)
    assert timing.clock_messages == 201
    assert timing.sim_seconds == pytest.approx(2.0, abs=1e-9)
    assert timing.wall_seconds == pytest.approx(2.0 / rtf, rel=1e-9)
    assert timing.real_time_factor == pytest.approx(rtf, rel=1e-6)
    assert (timing.midpoints, timing.updates, timing.midpoints_answered) == (51, 51, 1.0)
    assert "real-time factor" in timing.format()


def test_unanswered_midpoints_count_in_a_namespaced_bag(tmp_path: Path) -> None:
    bag = tmp_path / "rig2.mcap"
    _write(bag, 1.0, 4.0, answered_every=5, namespace="/rig2")
    timing = run_timing(bag)
    assert timing.midpoints == 101
    assert timing.updates == 101 - 20
    assert timing.midpoints_answered == pytest.approx(81 / 101)
    summary = timing.summary()
    assert summary["real_time_factor"] == pytest.approx(1.0)
    assert summary["midpoints_answered"] == pytest.approx(81 / 101)


def test_a_window_without_clock_messages_is_an_error_naming_the_bag(tmp_path: Path) -> None:
    bag = tmp_path / "short.mcap"
    _write(bag, 1.0, 1.0, answered_every=0)
    with pytest.raises(ValueError, match=r"short\.mcap.*/clock"):
        run_timing(bag, 5.0, 6.0)


@pytest.mark.parametrize("rtf", [1.0, 0.25])
def test_the_update_lag_is_the_sim_time_from_the_stamp_to_the_publish(tmp_path: Path,
                                                                    rtf: float) -> None:
    bag = tmp_path / "late.mcap"
    lag_wall_ns = 24_000_000  # 24 ms of wall time: 24 ms of sim time in real time, 6 at 0.25
    _write(bag, rtf, 4.0, answered_every=0, lag_wall_ns=lag_wall_ns)
    timing = run_timing(bag, 1.0, 3.0)
    expected_ms = 24.0 * rtf
    assert timing.update_lag_median_ms == pytest.approx(expected_ms, abs=1e-6)
    assert timing.update_lag_p90_ms == pytest.approx(expected_ms, abs=1e-6)
    assert timing.update_lag_max_ms == pytest.approx(expected_ms, abs=1e-6)
    assert f"update lag {expected_ms:.1f} ms of sim time" in timing.format()
    assert timing.summary()["update_lag_median_ms"] == pytest.approx(expected_ms, abs=1e-6)
    # no lag to speak of: published with the measurement (a lockstep graph)
    prompt = tmp_path / "prompt.mcap"
    _write(prompt, rtf, 4.0, answered_every=0)
    assert abs(run_timing(prompt, 1.0, 3.0).update_lag_max_ms) < 1e-3


def test_a_bag_without_updates_has_no_lag(tmp_path: Path) -> None:
    bag = tmp_path / "unanswered.mcap"
    _write(bag, 1.0, 1.0, answered_every=1)  # every midpoint left unanswered
    timing = run_timing(bag)
    assert timing.updates == 0 and timing.update_lag_median_ms is None
    assert "update lag" not in timing.format()


def test_system_clock_stamps_are_told_apart_and_timed_by_publish_time(tmp_path: Path) -> None:
    """The rehearsal's stamps are system times: the window is read on the publish times, an
    update's lag is its publish time minus its stamp, the real-time factor stays /clock's."""
    bag = tmp_path / "rehearsal.mcap"
    lag_wall_ns = 24_000_000
    _write(bag, 0.5, 4.0, answered_every=0, lag_wall_ns=lag_wall_ns, system_stamps=True)
    t0 = WALL0 * 1e-9 + 2.0  # s of system time: sim time 1 s at rtf 0.5
    timing = run_timing(bag, t0, t0 + 4.0)
    assert timing.stamp_clock == "system"
    assert timing.clock_messages == 201  # sim time 1 to 3 s, published over 4 s
    assert timing.real_time_factor == pytest.approx(0.5, rel=1e-6)
    assert (timing.midpoints, timing.updates) == (51, 51)
    assert timing.update_lag_median_ms == pytest.approx(24.0, abs=1e-3)  # wall ms, not sim
    assert timing.update_lag_max_ms == pytest.approx(24.0, abs=1e-3)
    assert "update lag 24.0 ms of system time" in timing.format()
    sim_bag = tmp_path / "sim.mcap"
    _write(sim_bag, 0.5, 4.0, answered_every=0, lag_wall_ns=lag_wall_ns)
    assert run_timing(sim_bag, 1.0, 3.0).stamp_clock == "sim"
