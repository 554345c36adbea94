"""The clock of the simulator's stamps (stamp_clock.py) and how the realtime engine anchors it.

The engine tests run the ROS-free RealtimeEngine on a real Simulation for a fraction of a
second; they assert on order and on bounds that a slow machine only widens (a stamp is never
later than the system time it was published at; a pause moves the stamps on by at least the
paused time), never on a wall-clock window.
"""

from __future__ import annotations

import threading
import time

import pytest

from ccr_common.params import ParameterError
from ccr_sim.engine import Hooks
from ccr_sim.params import SimParams
from ccr_sim.realtime import RealtimeEngine
from ccr_sim.simulation import Simulation
from ccr_sim.stamp_clock import StampClock


def test_sim_stamps_are_sim_time_whatever_the_anchor() -> None:
    clock = StampClock("sim", 350_000)
    clock.anchor(10, 1_700_000_000_000_000_000)
    assert [clock.stamp_ns(k) for k in (0, 1, 3)] == [0, 350_000, 1_050_000]


def test_system_stamps_are_the_anchor_plus_sim_time_in_integer_ns() -> None:
    epoch = 1_700_000_000_123_456_789
    clock = StampClock("system", 350_000)
    clock.anchor(4, epoch)
    assert clock.stamp_ns(4) == epoch
    assert clock.stamp_ns(7) == epoch + 3 * 350_000  # exact: no float on the way
    half = StampClock("system", 1_000_000, real_time_factor=0.5)
    half.anchor(0, epoch)
    assert half.stamp_ns(3) == epoch + 6_000_000  # 3 ms of sim time take 6 ms of wall time
    before = time.time_ns()
    assert before - 10**9 < StampClock("system", 1000).stamp_ns(0) <= time.time_ns()
    with pytest.raises(ValueError, match="stamp clock 'wall'"):
        StampClock("wall", 1000)


def test_system_stamps_need_the_realtime_mode() -> None:
    with pytest.raises(ParameterError, match="'stamp_clock'.*realtime"):
        SimParams.from_mapping({"stamp_clock": "system", "timing_mode": "lockstep",
                                "dt": 1e-3, "control_period": 0.01})
    with pytest.raises(ParameterError, match="'stamp_clock'"):
        SimParams.from_mapping({"stamp_clock": "wall"})
    assert SimParams.from_mapping({"stamp_clock": "system"}).stamp_clock == "system"


class _Recorder:
    """The engine's hooks: every emission's step, sim time, stamp and the system time then."""

    def __init__(self, sim: Simulation, stall_at_k: int | None = None,
                 stall: float = 0.0) -> None:
        self.sim = sim
        self.rows: list[tuple[int, int, int, int]] = []
        self.stall_at_k = stall_at_k
        self.stall = stall
        self.lock = threading.Lock()

    def emit(self, due: frozenset[str]) -> list:
        if due:
            with self.lock:
                self.rows.append((self.sim.k, self.sim.t_ns, self.sim.stamp_ns,
                                  time.time_ns()))
            if self.stall_at_k is not None and self.sim.k >= self.stall_at_k:
                self.stall_at_k = None
                time.sleep(self.stall)  # the plant thread held up: the pacer slips
        return []

    def taken(self) -> list[tuple[int, int, int, int]]:
        with self.lock:
            return list(self.rows)

    def wait_for_k(self, k: int, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.taken() or self.taken()[-1][0] < k:
            assert time.monotonic() < deadline, f"the engine did not reach step {k}"
            time.sleep(0.01)


def _engine(chain, true_start, **params) -> tuple[RealtimeEngine, _Recorder]:
    p = SimParams.from_mapping({"dt": 2e-3, "clock_rate": 100.0, "plant_state_rate": 50.0,
                                "marker_rate": 25.0, "shape_rate": 0.0,
                                "stamp_clock": "system", **params})
    sim = Simulation(p, chain=chain, q_start=true_start)
    rec = _Recorder(sim)
    failures: list[BaseException] = []
    engine = RealtimeEngine(sim, p, Hooks(emit=rec.emit, diverged=lambda _r: None,
                                          repeat=lambda _s: None), crashed=failures.append)
    engine.failures = failures  # type: ignore[attr-defined]
    return engine, rec


def _check_order(rows: list[tuple[int, int, int, int]]) -> None:
    for k, _t, stamp, published in rows:
        assert stamp <= published, f"step {k} stamped after it was published"
    stamps = [r[2] for r in rows]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False)), "stamps went back"


def test_system_stamps_follow_the_paced_plant_and_a_pause(chain, true_start) -> None:
    engine, rec = _engine(chain, true_start, max_lag=5.0)
    started = time.time_ns()
    engine.start()
    try:
        rec.wait_for_k(100)
        t_paused = engine.set_paused(True)
        paused_at = time.time_ns()
        time.sleep(0.3)
        resumed_at = time.time_ns()
        engine.set_paused(False)
        k_paused = round(t_paused / 2e-3)
        rec.wait_for_k(k_paused + 100)
    finally:
        engine.stop()
    assert not engine.failures  # type: ignore[attr-defined]
    rows = rec.taken()
    _check_order(rows)
    before = [r for r in rows if r[0] <= k_paused]
    after = [r for r in rows if r[0] > k_paused]
    assert len(before) >= 20 and len(after) >= 20  # /clock every 5 steps
    assert rows[0][2] >= started  # anchored when it started
    # between anchors a stamp is the anchor plus sim time, to the nanosecond
    offsets = {stamp - t for k, t, stamp, _ in rows if 0 < k <= k_paused}
    assert len(offsets) == 1
    offsets_after = {stamp - t for _, t, stamp, _ in after}
    assert len(offsets_after) == 1
    # resumed: the stamps moved on by at least the time it stood still
    assert offsets_after.pop() - offsets.pop() >= resumed_at - paused_at
    assert after[0][2] >= resumed_at


def test_system_stamps_follow_a_slip(chain, true_start) -> None:
    """Held up longer than max_lag, the pacer drops the lost sim time; the stamps jump with it
    and stay at or before the system time they were published at."""
    engine, rec = _engine(chain, true_start, max_lag=0.05)
    rec.stall_at_k, rec.stall = 40, 0.3
    engine.start()
    try:
        rec.wait_for_k(150)
    finally:
        engine.stop()
    assert not engine.failures  # type: ignore[attr-defined]
    assert engine.pacer.slips >= 1
    rows = rec.taken()
    _check_order(rows)
    offsets = sorted({stamp - t for k, t, stamp, _ in rows if k > 0})
    assert len(offsets) >= 2 and offsets[-1] - offsets[0] >= 250_000_000  # most of the stall
