"""CommandApplied from the simulator: a displacement command's stamp copied exactly, ``applied``
the stamp of the plant step from which the plant holds it, so that applied - stamp is the time
the command waited for the plant. The engines (ROS-free) first, then the node over topics."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
import pytest

from ccr_common import topics
from ccr_common.stamps import set_ns, to_ns
from ccr_sim.engine import Hooks
from ccr_sim.lockstep import LockstepEngine
from ccr_sim.params import SimParams
from ccr_sim.realtime import RealtimeEngine
from ccr_sim.simulation import Simulation


@dataclass
class Stamp:
    """A stamp as a message carries it (any object with sec and nanosec)."""

    sec: int
    nanosec: int


class _Applied:
    def __init__(self) -> None:
        self.rows: list[tuple[Stamp, int, np.ndarray]] = []
        self.lock = threading.Lock()

    def __call__(self, stamp, applied_ns: int, values: np.ndarray) -> None:
        with self.lock:
            self.rows.append((stamp, applied_ns, values.copy()))

    def taken(self) -> list[tuple[Stamp, int, np.ndarray]]:
        with self.lock:
            return list(self.rows)


def _hooks(applied: _Applied) -> Hooks:
    return Hooks(emit=lambda _due: [], diverged=lambda _r: None, repeat=lambda _s: None,
                 applied=applied)


def test_lockstep_reports_each_matched_displacement_command_at_its_boundary(
        chain, true_start) -> None:
    p = SimParams.from_mapping({"timing_mode": "lockstep", "dt": 1e-3, "control_period": 0.01,
                                "actuation_mode": "displacement"})
    sim = Simulation(p, chain=chain, q_start=true_start)
    applied = _Applied()
    engine = LockstepEngine(sim, p, _hooks(applied))
    engine.start()
    rest = sim.actuator.displacement_cmd.copy()
    for k in range(3):
        goal = rest + 1e-4 * (k + 1)
        stamp = Stamp(0, 10_000_000 * k)
        assert engine.offer(Stamp(0, 10_000_000 * k + 1), lambda g=goal: g) == "future"
        assert engine.offer(stamp, lambda g=goal: g) == "match"
        assert engine.offer(stamp, lambda g=goal: g) == "stale"  # the period ran on
    rows = applied.taken()
    assert [(to_ns(s), a) for s, a, _ in rows] == [(10_000_000 * k,) * 2 for k in range(3)]
    np.testing.assert_array_equal(rows[2][2], rest + 1e-4 * 3)
    assert engine.applied == 3
    # a refused command ends the wait but holds nothing: nothing applied
    assert engine.offer(Stamp(0, 30_000_000), lambda: None) == "match"
    assert len(applied.taken()) == 3


def _realtime(chain, true_start, **params) -> tuple[RealtimeEngine, _Applied]:
    p = SimParams.from_mapping({"dt": 1e-3, "clock_rate": 100.0, "plant_state_rate": 50.0,
                                "shape_rate": 0.0, "actuation_mode": "displacement",
                                "max_lag": 30.0, **params})
    sim = Simulation(p, chain=chain, q_start=true_start)
    applied = _Applied()
    engine = RealtimeEngine(sim, p, _hooks(applied), crashed=pytest.fail)
    return engine, applied


def _wait(predicate, what: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.005)


@pytest.mark.parametrize("stamp_clock", ["sim", "system"])
def test_realtime_applied_is_when_the_plant_took_it(chain, true_start, stamp_clock) -> None:
    """A command offered while the plant is paused waits for it: applied is the stamp of the
    step the plant paused at, the delay exactly the time from the command's stamp to there."""
    engine, applied = _realtime(chain, true_start, stamp_clock=stamp_clock)
    sim = engine.sim
    engine.start()
    try:
        _wait(lambda: sim.k >= 60, "60 plant steps")
        engine.set_paused(True)
        k_paused = sim.k
        held_at = sim.stamps.stamp_ns(k_paused)  # no step until the resume
        waited = 123_456_789  # ns from the command's measurement to the plant's step
        stamp_ns = held_at - waited
        stamp = set_ns(Stamp(0, 0), stamp_ns)
        goal = sim.actuator.displacement_cmd + 2e-4
        engine.offer("displacement", goal, stamp)
        engine.set_paused(False)
        _wait(lambda: applied.taken(), "the command applied")
        engine.offer("displacement", goal + 1e-4)  # the servos' states: no stamp, no report
        _wait(lambda: np.allclose(sim.actuator.displacement_cmd, goal + 1e-4), "held")
        engine.offer("tension", np.zeros(3), Stamp(0, 1))  # another mode's: not held
        _wait(lambda: engine.ignored == 1, "the other mode's command ignored")
    finally:
        engine.stop()
    (got, applied_ns, values), = applied.taken()
    assert got is stamp and to_ns(got) == stamp_ns
    assert applied_ns == held_at and applied_ns - to_ns(got) == waited
    np.testing.assert_array_equal(values, goal)
    assert engine.applied == 1 and engine.ignored == 1


def test_tension_commands_are_not_reported(chain, true_start) -> None:
    engine, applied = _realtime(chain, true_start, actuation_mode="tension")
    engine.start()
    try:
        engine.offer("tension", np.array([1.0, 0.0, 0.0]), Stamp(0, 0))
        _wait(lambda: engine.sim.actuator.tensions(engine.sim.q, engine.sim.qd)[0] == 1.0,
              "the tension held")
    finally:
        engine.stop()
    assert applied.taken() == [] and engine.applied == 0


# ---------------------------------------------------------------------------- over topics
def test_the_node_publishes_each_applied_command(start_sim, ros_peer) -> None:
    """Realtime, system stamps (the rehearsal's clock): commands stamped like measurements a
    few ms old come back on /ccr/command_applied with their stamps to the nanosecond (epoch
    stamps: a float would lose them), applied no earlier, the displacements held."""
    from ccr_msgs.msg import CommandApplied, TendonCommand

    ros_peer.record(CommandApplied, topics.COMMAND_APPLIED, key="applied")
    pub = ros_peer.publisher(TendonCommand, topics.TENDON_COMMAND)
    start_sim("applied", timing_mode="realtime", dt=2e-3, clock_rate=100.0,
              plant_state_rate=20.0, actuation_mode="displacement", stamp_clock="system")
    node = ros_peer.node
    ros_peer.wait_for(lambda: node.count_subscribers(topics.TENDON_COMMAND) > 0
                      and node.count_publishers(topics.COMMAND_APPLIED) > 0, 30, "the sim")
    sent: dict[tuple[int, int], list[float]] = {}
    for i in range(8):
        cmd = TendonCommand()
        stamp_ns = time.time_ns() - 7_000_000 + 17  # a measurement 7 ms old, odd nanoseconds
        set_ns(cmd.header.stamp, stamp_ns)
        cmd.names = ["u3", "u1", "u2"]
        cmd.displacement = [1e-5 * i, 2e-5 * i, -1e-5 * i]
        pub.publish(cmd)
        sent[(cmd.header.stamp.sec, cmd.header.stamp.nanosec)] = [2e-5 * i, -1e-5 * i,
                                                                   1e-5 * i]
        time.sleep(0.05)
    ros_peer.wait_for(lambda: len(ros_peer.got("applied")) >= 1, 20, "a command applied")
    time.sleep(0.2)
    got = ros_peer.got("applied")
    for msg in got:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert key in sent, key  # copied exactly
        assert to_ns(msg.applied) >= to_ns(msg.header.stamp)
        assert list(msg.names) == ["u1", "u2", "u3"] and msg.header.frame_id == "ccr_sim"
        assert list(msg.displacement) == pytest.approx(sent[key], abs=0)
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in got]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
