"""ccr_sim_node in its own process, driven over topics and services by a peer in the test.

Most tests run the node in lockstep: the test answers every plant state with a command stamped
with that state's stamp (the lockstep contract of ccr_sim/lockstep.py), so the node only
computes while the test lets it, and results do not depend on the machine's load. Larger steps
than the paper's 3.5e-4 s are used where a test needs many seconds of sim time; they are named
at each test.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from ccr_common import stamps, topics
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task
from ccr_msgs.msg import ControllerState, MarkerArray, PlantState, TendonCommand
from ros_helpers import node_command, params_file

REPO = Path(__file__).resolve().parents[3]
CONTROLLER_NODE = REPO / "src" / "ccr_controller" / "ccr_controller" / "node.py"
CONTROLLER_CONFIG = REPO / "src" / "ccr_controller" / "config" / "controller.yaml"

LOCKSTEP = {"timing_mode": "lockstep", "dt": 1e-3, "control_period": 0.01,
            "diagnostics_period": 0.5}


def ns(msg: Any) -> int:
    return stamps.to_ns(msg.header.stamp)


def diag(msg: DiagnosticArray) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


class Responder:
    """A scripted controller: answers each new plant-state stamp once, with command_for(i, msg).

    command_for returns the TendonCommand fields (names, tension, displacement) or None.
    """

    def __init__(self, peer, command_for: Callable[[int, PlantState], dict | None]) -> None:
        self.command_for = command_for
        self.pub = peer.publisher(TendonCommand, topics.TENDON_COMMAND)
        self.lock = threading.Lock()
        self.seen: set[int] = set()
        self.states: list[PlantState] = []
        self.peer = peer
        self.key = peer.record(PlantState, topics.PLANT_STATE, key="plant_state",
                               callback=self._on_state)

    def close(self) -> None:
        self.peer.forget(self.key)
        self.peer.node.destroy_publisher(self.pub)

    def _on_state(self, msg: PlantState) -> None:
        stamp = ns(msg)
        with self.lock:
            if stamp in self.seen:
                return
            self.seen.add(stamp)
            index = len(self.states)
            self.states.append(msg)
        fields = self.command_for(index, msg)
        if fields is None:
            return
        cmd = TendonCommand()
        cmd.header.stamp = msg.header.stamp
        cmd.names = list(fields.get("names", []))
        cmd.tension = [float(v) for v in fields.get("tension", [])]
        cmd.displacement = [float(v) for v in fields.get("displacement", [])]
        self.pub.publish(cmd)

    def distinct(self) -> list[PlantState]:
        with self.lock:
            return list(self.states)

    def wait_states(self, peer, count: int, timeout: float) -> list[PlantState]:
        peer.wait_for(lambda: len(self.distinct()) >= count, timeout, f"{count} plant states")
        return self.distinct()


def constant(tension: list[float]) -> Callable[[int, PlantState], dict]:
    return lambda i, msg: {"tension": tension}


def paused_at(message: str) -> int:
    """The sim time [ns] of a ~/pause reply ("paused at t = 1.230000 s")."""
    match = re.fullmatch(r"(?:paused|running) at t = ([0-9.]+) s", message)
    assert match, message
    return stamps.seconds_to_ns(float(match.group(1)))


def set_parameter(peer, name: str, value: str | float):
    if isinstance(value, str):
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    req = SetParameters.Request()
    req.parameters = [Parameter(name=name, value=pv)]
    return peer.call(SetParameters, "/ccr_sim/set_parameters", req).results[0]


# ---------------------------------------------------------------------------- bad input
def test_bad_commands_are_rejected_and_the_last_valid_one_is_kept(start_sim, ros_peer) -> None:
    nan = float("nan")
    script = {
        0: {"tension": [1.0, 0.0, 0.0]},
        1: {"tension": [1.0, 2.0]},                                   # wrong length
        2: {"tension": [nan, 0.0, 0.0]},                              # NaN
        3: {"names": ["u1", "u2", "u9"], "tension": [5.0, 5.0, 5.0]},  # unknown pair
        4: {"names": ["u3", "u1", "u2"], "tension": [-1.0, 2.0, 0.5]},  # valid, reordered
    }
    responder = Responder(ros_peer, lambda i, msg: script.get(i, script[4]))
    ros_peer.record(DiagnosticArray, topics.DIAGNOSTICS, key="diag")
    proc = start_sim("bad", **LOCKSTEP)
    states = responder.wait_states(ros_peer, 8, timeout=60)
    tensions = [list(s.tension) for s in states[:7]]
    held = [1.0, 0.0, 0.0]
    assert tensions == [[0.0] * 3, held, held, held, held, [2.0, 0.5, -1.0], [2.0, 0.5, -1.0]]

    def rejected_count() -> int:
        d = [diag(m) for m in ros_peer.got("diag")]
        return max((int(v["commands_rejected"]) for v in d), default=0)

    ros_peer.wait_for(lambda: rejected_count() == 3, 10, "3 rejections on /diagnostics")
    last = ros_peer.got("diag")[-1]
    assert last.status[0].level == DiagnosticStatus.WARN
    assert "not a permutation" in diag(last)["last_rejection"]
    out = proc.output()  # every new reason is logged
    assert out.count("rejected tendon command") == 3
    assert "2 entries" in out and "NaN" in out and "not a permutation" in out

    # an unknown actuation mode is refused; the node keeps its mode and keeps running
    result = set_parameter(ros_peer, "actuation_mode", "torque")
    assert not result.successful and "unknown mode" in result.reason
    result = set_parameter(ros_peer, "dt", 0.1)
    assert not result.successful and "read-only" in result.reason
    # displacement mode is known: now a tension-only command has the wrong arrays
    n_before = len(responder.distinct())
    assert set_parameter(ros_peer, "actuation_mode", "displacement").successful
    ros_peer.wait_for(lambda: rejected_count() >= 6, 20, "tension-only commands rejected")
    assert len(responder.distinct()) > n_before + 2  # the run went on, period after period
    d = diag(ros_peer.got("diag")[-1])
    assert d["actuation_mode"] == "displacement" and d["parameter_rejections"] == "2"
    assert "displacement[] has 0 entries" in d["last_rejection"]
    assert proc.returncode is None


# ---------------------------------------------------------------------------- services
def test_pause_resume_and_reset_in_lockstep(start_sim, ros_peer) -> None:
    responder = Responder(ros_peer, constant([6.0, 4.0, -4.0]))
    start_sim("services", **LOCKSTEP)
    first = responder.wait_states(ros_peer, 10, timeout=60)[0]
    q_start = list(first.q)
    assert list(first.qdot) == [0.0] * len(q_start)

    reply = ros_peer.call(SetBool, "/ccr_sim/pause", SetBool.Request(data=True))
    assert reply.success
    # paused at a boundary: its state was the last one published (it may still be on its way)
    t_paused = paused_at(reply.message)
    ros_peer.wait_for(lambda: any(ns(s) == t_paused for s in responder.distinct()), 10,
                      "the boundary the sim paused at")
    time.sleep(1.0)
    assert max(ns(s) for s in responder.distinct()) == t_paused  # no period ran while paused
    n_paused = len(responder.distinct())
    assert ros_peer.call(SetBool, "/ccr_sim/pause", SetBool.Request(data=False)).success
    responder.wait_states(ros_peer, n_paused + 5, timeout=20)

    moved = responder.distinct()[-1]
    assert max(abs(a - b) for a, b in zip(moved.q, q_start, strict=True)) > 1e-3
    before = ns(moved)
    reply = ros_peer.call(Trigger, "/ccr_sim/reset", Trigger.Request())
    assert reply.success and "reset" in reply.message

    def reset_state() -> PlantState | None:
        for m in ros_peer.got("plant_state"):
            if ns(m) >= before and list(m.q) == q_start and not any(m.qdot):
                return m
        return None

    ros_peer.wait_for(lambda: reset_state() is not None, 10, "the reset state")
    assert ns(reset_state()) >= before  # sim time never goes back
    responder.wait_states(ros_peer, len(responder.distinct()) + 3, timeout=20)  # and runs on


def test_lockstep_started_paused_sends_nothing_before_the_start(start_sim, ros_peer) -> None:
    """start_paused in lockstep: the first boundary (t = 0) is published at ~/pause false, not
    at start-up, so a node that unpauses once the graph is wired (ccr-experiment, after the
    recorder matched every publisher) has the run's first exchange recorded; a reset before
    the start sends nothing either."""
    responder = Responder(ros_peer, constant([1.0, 0.0, 0.0]))
    ros_peer.record(Clock, topics.CLOCK, key="clock")
    start_sim("first_boundary", **LOCKSTEP, start_paused=True)
    time.sleep(1.5)  # well past a resend period
    assert ros_peer.call(Trigger, "/ccr_sim/reset", Trigger.Request()).success
    time.sleep(0.3)
    assert responder.distinct() == [] and ros_peer.got("clock") == []
    assert ros_peer.call(SetBool, "/ccr_sim/pause", SetBool.Request(data=False)).success
    states = responder.wait_states(ros_peer, 5, timeout=30)
    assert [ns(m) for m in states[:5]] == [k * 10_000_000 for k in range(5)]
    assert list(states[1].tension) == [1.0, 0.0, 0.0]  # the answer to t = 0 was taken


def test_realtime_clock_keeps_time_and_stops_while_paused(start_sim, ros_peer) -> None:
    """Realtime: /clock follows the wall clock (never ahead of it; behind it only as far as a
    loaded machine can push it), stops while paused, no catch-up after; commands apply within a
    few periods of plant state and bad ones are rejected there too."""
    ros_peer.record(Clock, topics.CLOCK, key="clock")
    ros_peer.record(PlantState, topics.PLANT_STATE, key="state")
    ros_peer.record(DiagnosticArray, topics.DIAGNOSTICS, key="diag")
    pub = ros_peer.publisher(TendonCommand, topics.TENDON_COMMAND)
    # dt = 2 ms keeps this test's CPU use low; the real-time figures come from studies/bench_sim.py
    start_sim("realtime", timing_mode="realtime", dt=2e-3, clock_rate=200.0,
              plant_state_rate=20.0, marker_rate=25.0)

    def clock() -> float:
        msgs = ros_peer.got("clock")
        return max((stamps.to_seconds(m.clock) for m in msgs), default=-1.0)

    ros_peer.wait_for(lambda: clock() > 0.5, 30, "/clock past 0.5 s")
    c0, w0 = clock(), time.monotonic()
    time.sleep(2.0)
    rtf = (clock() - c0) / (time.monotonic() - w0)
    # the pacer never runs ahead (the slack: /clock's delivery delay at c0); the lower bound
    # only says it ran, as it does beside a busy loop per core
    assert 0.2 < rtf < 1.3, f"real-time factor {rtf:.3f}"

    reply = ros_peer.call(SetBool, "/ccr_sim/pause", SetBool.Request(data=True))
    assert reply.success
    c_paused = paused_at(reply.message) * 1e-9
    time.sleep(1.0)
    assert clock() <= c_paused + 1e-9  # nothing stepped after the reply
    assert ros_peer.call(SetBool, "/ccr_sim/pause", SetBool.Request(data=False)).success
    w1 = time.monotonic()
    ros_peer.wait_for(lambda: clock() > c_paused + 0.2, 10, "/clock after resume")
    time.sleep(0.5)
    # no catch-up burst: the paused wall time is not made up for
    assert clock() - c_paused < 1.3 * (time.monotonic() - w1) + 0.05

    def tension_seen(value: float) -> bool:
        return any(m.tension and m.tension[0] == value for m in ros_peer.got("state"))

    cmd = TendonCommand()
    cmd.tension = [1.25, 0.0, -0.5]
    sent_at = clock()
    pub.publish(cmd)
    ros_peer.wait_for(lambda: tension_seen(1.25), 5, "the command in the plant state")
    applied_at = min(ns(m) for m in ros_peer.got("state") if m.tension and m.tension[0] == 1.25)
    assert applied_at * 1e-9 - sent_at < 1.0  # s of sim time: a few plant-state periods
    cmd.tension = [float("nan"), 0.0, 0.0]
    pub.publish(cmd)
    ros_peer.wait_for(lambda: any(diag(m)["commands_rejected"] == "1"
                                  for m in ros_peer.got("diag")), 5, "the rejection")
    n = len(ros_peer.got("state"))
    ros_peer.wait_for(lambda: len(ros_peer.got("state")) > n + 5, 5, "more plant states")
    assert list(ros_peer.got("state")[-1].tension) == [1.25, 0.0, -0.5]  # last valid kept


def test_system_stamps_with_sim_time_on_clock(start_sim, ros_peer) -> None:
    """stamp_clock system (the rehearsal): markers, plant states and diagnostics are stamped
    with the system time of their plant instant, never later than they arrive; one marker
    frame after another is 40 ms of stamp time, as of sim time; /clock stays sim time."""
    received: dict[str, list[tuple[int, Any]]] = {"markers": [], "state": [], "diag": []}
    lock = threading.Lock()

    def keep(key: str) -> Callable[[Any], None]:
        def on_msg(msg: Any) -> None:
            with lock:
                received[key].append((time.time_ns(), msg))
        return on_msg

    ros_peer.record(MarkerArray, topics.MARKERS, key="markers", callback=keep("markers"))
    ros_peer.record(PlantState, topics.PLANT_STATE, key="state", callback=keep("state"))
    ros_peer.record(DiagnosticArray, topics.DIAGNOSTICS, key="diag", callback=keep("diag"))
    ros_peer.record(Clock, topics.CLOCK, key="clock")
    started = time.time_ns()
    # max_lag: no slip (a re-anchor) while the test looks, even on a loaded machine
    start_sim("system_stamps", timing_mode="realtime", dt=2e-3, clock_rate=100.0,
              plant_state_rate=20.0, marker_rate=25.0, stamp_clock="system", max_lag=30.0,
              marker_occlusion_probability=0.0)
    ros_peer.wait_for(lambda: len(ros_peer.got("markers")) >= 10
                      and len(ros_peer.got("state")) >= 5 and ros_peer.got("diag"), 30,
                      "markers, plant states and diagnostics")
    with lock:
        got = {k: list(v) for k, v in received.items()}
    for key, rows in got.items():
        for arrived, msg in rows:
            assert started <= ns(msg) <= arrived, key
    frames = [m for _, m in got["markers"]]
    offsets = {ns(m) - m.frame_number * 40_000_000 for m in frames[1:]}
    assert len(offsets) == 1  # frames 40 ms apart on the stamps, as in sim time
    clock = max(stamps.to_seconds(m.clock) for m in ros_peer.got("clock"))
    assert 0.0 < clock < 3600.0  # sim time, not the epoch


def test_marker_frames_leave_after_their_capture_latency(start_sim, ros_peer) -> None:
    """capture_latency 50 ms, in lockstep (period 10 ms): a frame stamped t is published when
    the sim reaches t + 50 ms, which it does only once the test answered the boundary at
    t + 40 ms. So when the frame arrives, the test has seen that state: causal, whatever the
    machine's load. The frames keep their capture stamps (25 Hz) and their order."""
    responder = Responder(ros_peer, constant([1.0, 0.0, 0.0]))
    seen_at_arrival: list[tuple[int, int, int]] = []  # (stamp, frame number, newest state)

    def on_markers(msg: MarkerArray) -> None:
        newest = max((ns(s) for s in responder.distinct()), default=-1)
        seen_at_arrival.append((ns(msg), msg.frame_number, newest))

    ros_peer.record(MarkerArray, topics.MARKERS, key="markers", callback=on_markers)
    start_sim("capture", **LOCKSTEP, marker_rate=25.0, capture_latency=0.05)
    def first_arrivals() -> list[tuple[int, int, int]]:
        # a boundary that waits is re-sent with its frames (for late joiners): the first counts
        firsts: dict[int, tuple[int, int, int]] = {}
        for row in list(seen_at_arrival):
            firsts.setdefault(row[1], row)
        return list(firsts.values())

    ros_peer.wait_for(lambda: len(first_arrivals()) >= 10, 60, "10 marker frames")
    rows = first_arrivals()[:10]
    assert [stamp for stamp, _, _ in rows] == [40_000_000 * j for j in range(10)]
    assert [n for _, n, _ in rows] == list(range(10))
    for stamp, _, newest in rows:
        assert newest >= stamp + 40_000_000, (stamp, newest)


# ---------------------------------------------------------------------------- determinism
def test_start_paused_waits_for_the_pause_service(start_sim, ros_peer) -> None:
    """start_paused: nothing runs (no /clock past 0, no markers) until ~/pause false."""
    ros_peer.record(Clock, topics.CLOCK, key="clock")
    ros_peer.record(MarkerArray, topics.MARKERS, key="markers")
    start_sim("paused", timing_mode="realtime", dt=2e-3, clock_rate=100.0, marker_rate=25.0,
              plant_state_rate=20.0, start_paused=True)

    def clock() -> float:
        msgs = ros_peer.got("clock")
        return max((stamps.to_seconds(m.clock) for m in msgs), default=-1.0)

    time.sleep(1.5)
    assert clock() <= 0.0 and len(ros_peer.got("markers")) <= 1
    assert ros_peer.call(SetBool, "/ccr_sim/pause", SetBool.Request(data=False)).success
    ros_peer.wait_for(lambda: clock() > 0.5 and len(ros_peer.got("markers")) >= 5, 20,
                      "/clock and markers after the start")


def test_lockstep_runs_with_the_same_seed_are_identical(start_sim, ros_peer) -> None:
    """Two runs, same seed: identical plant-state and marker streams, message for message.

    The scripted controller feeds the midpoint back, so any difference would grow."""
    def feedback(i: int, msg: PlantState) -> dict:
        m = msg.midpoint
        return {"tension": [float(np.clip(4e3 * (0.316 - m.x), -20, 20)),
                            float(np.clip(4e3 * (0.002 - m.y), -20, 20)),
                            float(np.clip(-4e3 * (0.316 - m.x), -20, 20))]}

    params = {**LOCKSTEP, "marker_rate": 100.0, "marker_noise_mm": 0.5,
              "marker_occlusion_probability": 0.05, "seed": 7}
    runs = []
    for run in range(2):
        ros_peer.messages.clear()
        responder = Responder(ros_peer, feedback)
        key = ros_peer.record(MarkerArray, topics.MARKERS, key=f"markers{run}")
        proc = start_sim(f"det{run}", **params)
        states = responder.wait_states(ros_peer, 41, timeout=90)[:41]
        ros_peer.wait_for(lambda k=key: len({ns(m) for m in ros_peer.got(k)}) >= 41, 20,
                          "41 marker frames")
        proc.kill()  # before the next run, so that only one simulator is on the domain
        markers = {}
        for m in ros_peer.got(key):
            markers.setdefault(ns(m), m)
        frames = [markers[s] for s in sorted(markers)[:41]]
        runs.append((
            [(ns(s), list(s.q), list(s.qdot), list(s.tension),
              (s.midpoint.x, s.midpoint.y, s.midpoint.z), s.kinetic_energy) for s in states],
            [(ns(f), f.frame_number, [(p.x, p.y, p.z) for p in f.positions], list(f.occluded))
             for f in frames]))
        responder.close()
        ros_peer.forget(key)
    (s1, m1), (s2, m2) = runs
    assert [s[0] for s in s1] == [10_000_000 * i for i in range(41)]
    assert s1 == s2
    assert m1 == m2
    # the streams are not trivially equal: the plant moved and the markers saw noise/dropout
    assert abs(s1[-1][4][0] - s1[0][4][0]) > 1e-4
    assert any(any(f[3]) for f in m1)


# ---------------------------------------------------------------------------- statics
@pytest.mark.slow
def test_constant_tensions_settle_at_the_static_equilibrium(start_sim, ros_peer, chain) -> None:
    """The node under constant tensions ends where solve_equilibrium (ccr-model equilibrium)
    says, within 0.5 mm.

    Settings for speed, both harmless for a rest point: dt = 2 ms (the fixed point of the
    integrator is the equilibrium for any dt; the plant is stable up to about 10 ms here) and
    12 s of sim time (slowest mode 3.4 Hz, decay rate 0.52 1/s). inertia_scale = 1: the statics
    are ccr_model's nominal ones (with 0.7 the rest point moves by ~0.1 mm, test_simulation).
    """
    u = [6.0, 4.0, -4.0]
    responder = Responder(ros_peer, constant(u))
    start_sim("settle", timing_mode="lockstep", dt=2e-3, control_period=0.1,
              inertia_scale=1.0, marker_rate=10.0)
    states = responder.wait_states(ros_peer, 121, timeout=240)
    assert ns(states[120]) == 12_000_000_000
    x0 = np.array([states[0].midpoint.x, states[0].midpoint.y, states[0].midpoint.z])
    xs = np.array([[s.midpoint.x, s.midpoint.y, s.midpoint.z] for s in states[111:121]])
    eq = solve_equilibrium(chain, tensions=np.array(u), q0=np.array(states[0].q))
    x_eq = task(chain, ChainState(chain, eq.q)).x
    assert np.linalg.norm(x_eq - x0) > 3e-3  # the tensions move the midpoint by mm
    err = np.linalg.norm(xs - x_eq, axis=1)
    assert err.max() < 0.5e-3, f"settled {1e3 * err.max():.3f} mm from the equilibrium"
    assert max(abs(v) for v in states[120].qdot) < 0.05


# ---------------------------------------------------------------------------- closed loop
@pytest.mark.slow
@pytest.mark.skipif(not CONTROLLER_NODE.exists(),
                    reason="ccr_controller_node is not written yet "
                           "(src/ccr_controller/ccr_controller/node.py is missing)")
def test_closed_loop_over_topics_matches_the_offline_run(start_sim, spawn, ros_peer,
                                                        tmp_path) -> None:
    """ccr_sim_node (lockstep, perfect sensing) + ccr_controller_node (plant state, adaptive)
    reach the regulation target like ccr-simulate with the same dt and control period: final
    error within 0.5 mm of the offline run's.

    Control at every step (the paper's loop; the adaptive run is converged, ~0.2 mm, after 1 s).
    With longer control periods the law saturates bang-bang at the bound, and round-off-level
    differences between the two plants' arithmetic (~1e-13 m) grow to full-scale command
    differences within 0.5 s, so instants before convergence are not comparable."""
    from ros_helpers import console_script

    duration, dt, period = 2.0, 3.5e-4, 3.5e-4
    offline = subprocess.run(
        [str(console_script("ccr-simulate")), "--scenario", "regulation", "--controller",
         "adaptive", "--duration", str(duration), "--dt", str(dt), "--control-period",
         str(period), "--json"], capture_output=True, text=True, timeout=600, check=False)
    assert offline.returncode == 0, offline.stderr[-2000:]
    summary = json.loads(offline.stdout)
    summary = summary.get("adaptive", summary)
    final_offline_mm = float(summary["final_error_mm"])

    ros_peer.record(ControllerState, topics.CONTROLLER_STATE, key="ctrl")
    # the offline run's plant: euler, true inertia 0.7, from ccr_model's zero-tension equilibrium
    start_sim("loop", timing_mode="lockstep", dt=dt, control_period=period,
              integrator="euler", start_state="nominal_equilibrium", publish_midpoint=True,
              marker_rate=25.0, start_paused=True)
    params: dict[str, Any] = {}
    if CONTROLLER_CONFIG.exists():
        from ccr_common.params import load_param_file
        params = load_param_file(CONTROLLER_CONFIG, node_name="ccr_controller")
    # one control update per plant state, i.e. per lockstep period (the watchdog's held
    # commands keep the stamp of the command they repeat, so lockstep never takes them for an
    # answer, whatever the wall-clock pace)
    params.update({"use_sim_time": True, "mode": "adaptive", "state_source": "plant",
                   "scenario": "regulation"})
    cfg = params_file(tmp_path / "controller.yaml", params)
    cmd = node_command("ccr_controller_node", "ccr_controller.node")
    ctrl = spawn([*cmd, "--ros-args", "--params-file", str(cfg)], name="ccr_controller_node")
    # the run starts only once this test hears the controller and the controller hears the
    # sim: a lockstep run needs no more than that to go, and its first states would be lost
    node = ros_peer.node
    ros_peer.wait_for(lambda: node.count_publishers(topics.CONTROLLER_STATE) > 0
                      and node.count_subscribers(topics.PLANT_STATE) > 0
                      and node.count_subscribers(topics.MIDPOINT) > 0
                      or ctrl.returncode is not None, 300, "the controller's topics")
    assert ctrl.returncode is None, ctrl.output()[-3000:]
    time.sleep(0.5)  # the last matches (discovery is per pair)
    assert ros_peer.call(SetBool, "/ccr_sim/pause", SetBool.Request(data=False)).success

    def last_stamp() -> float:
        msgs = ros_peer.got("ctrl")
        return max((ns(m) * 1e-9 for m in msgs), default=-1.0)

    ros_peer.wait_for(lambda: last_stamp() >= duration - 1e-9 or ctrl.returncode is not None,
                      600, f"controller state at t = {duration} s")
    assert ctrl.returncode is None, ctrl.output()[-3000:]
    msgs = sorted(ros_peer.got("ctrl"), key=ns)
    final = min(msgs, key=lambda m: abs(ns(m) * 1e-9 - duration))
    final_topics_mm = 1e3 * final.error_norm
    assert math.isfinite(final_topics_mm)
    assert 1e3 * msgs[0].error_norm > 2 * final_topics_mm  # it converged
    print(f"closed loop at t = {duration} s: over topics {final_topics_mm:.3f} mm, "
          f"offline {final_offline_mm:.3f} mm")
    assert abs(final_topics_mm - final_offline_mm) < 0.5, (final_topics_mm, final_offline_mm)


def test_a_bad_parameter_file_is_refused_with_the_key_named(spawn, tmp_path) -> None:
    from ros_helpers import console_script

    cfg = params_file(tmp_path / "bad.yaml", {
        "timing_mode": "lockstep", "dt": 1e-3, "control_period": 0.0015})
    proc = spawn([console_script("ccr_sim_node"), "--ros-args", "--params-file", str(cfg)],
                 name="ccr_sim_node-bad-params")
    assert proc.wait(timeout=60) == 2
    assert "parameter 'control_period': expected an integer multiple of dt" in proc.output()
